// Renders a glTF scene lit by an environment map with ReSTIR DI and GI (options set through
// restir_di_settings and restir_gi_settings), asks for AOV layers, prints the render's
// statistics and each layer's mean, and writes the image with its layers to an OpenEXR file.
// The command line
//
//   restir render SCENE -o OUT.exr --width 32 --height 24 --spp 4 --seed 3 --integrator restir
//     --max-depth 4 --candidates 8 --bsdf-candidates 2 --radius 3 --gi-spatial-samples 3
//     --gi-bias-correction talbot --aov albedo,normal,depth,m,w,gi.m
//     --env ENV --env-strength 0.5 --env-rotate 30
//
// writes the same file.
//
//   restir_options SCENE.gltf ENV.exr|ENV.hdr OUT.exr

#include <restir.h>

#include <cinttypes>
#include <cstdio>
#include <memory>
#include <vector>

namespace {

struct ContextDeleter {
    void operator()(restir_context* ctx) const { restir_context_free(ctx); }
};
struct SceneDeleter {
    void operator()(restir_scene* scene) const { restir_scene_free(scene); }
};
struct ResultDeleter {
    void operator()(restir_render_result* result) const { restir_render_result_free(result); }
};
using Context = std::unique_ptr<restir_context, ContextDeleter>;
using Scene = std::unique_ptr<restir_scene, SceneDeleter>;
using Result = std::unique_ptr<restir_render_result, ResultDeleter>;

int fail(const char* what, restir_result r, const restir_context* ctx) {
    std::fprintf(stderr, "restir_options: %s: %s: %s\n", what, restir_result_name(r),
                 ctx ? restir_context_last_error(ctx) : "");
    return 1;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 4) {
        std::fprintf(stderr, "usage: %s SCENE.gltf ENV.exr|ENV.hdr OUT.exr\n", argv[0]);
        return 2;
    }
    restir_context* raw_ctx = nullptr;
    restir_result r = restir_context_new(&raw_ctx);
    if (r != RESTIR_OK) return fail("restir_context_new", r, nullptr);
    Context ctx(raw_ctx);
    restir_scene* raw_scene = nullptr;
    r = restir_scene_load_file(ctx.get(), argv[1], &raw_scene);
    if (r != RESTIR_OK) return fail("restir_scene_load_file", r, ctx.get());
    Scene scene(raw_scene);

    // Every struct starts from the library's defaults (those of `restir render`).
    restir_di_settings di;
    restir_di_settings_init(&di, sizeof di);
    di.candidates = 8;
    di.bsdf_candidates = 2;
    di.radius = 3.0f;
    restir_gi_settings gi;
    restir_gi_settings_init(&gi, sizeof gi);
    gi.spatial_samples = 3;
    gi.bias_correction = RESTIR_BIAS_CORRECTION_TALBOT;
    restir_render_settings settings;
    restir_render_settings_init(&settings, sizeof settings);
    settings.width = 32;
    settings.height = 24;
    settings.spp = 4;
    settings.seed = 3;
    settings.integrator = RESTIR_INTEGRATOR_RESTIR;
    settings.max_depth = 4;
    settings.restir_di = &di;
    settings.restir_gi = &gi;
    settings.aovs = "albedo,normal,depth,m,w,gi.m";
    settings.env = argv[2];
    settings.env_strength = 0.5f;
    settings.env_rotate_degrees = 30.0f;

    restir_render_result* raw_result = nullptr;
    r = restir_render(ctx.get(), scene.get(), &settings, nullptr, nullptr, &raw_result);
    if (r != RESTIR_OK) return fail("restir_render", r, ctx.get());
    Result result(raw_result);

    restir_render_stats stats = {};
    stats.struct_size = sizeof stats;
    r = restir_render_result_stats(ctx.get(), result.get(), &stats);
    if (r != RESTIR_OK) return fail("restir_render_result_stats", r, ctx.get());
    std::printf("iterations %u camera_samples %" PRIu64 " rays %" PRIu64 " rejected %" PRIu64
                " cancelled %u di_shading_rays %" PRIu64 " gi_sample_rays %" PRIu64 "\n",
                stats.iterations, stats.camera_samples, stats.rays, stats.rejected_samples,
                stats.cancelled, stats.di_shading_rays, stats.gi_sample_rays);

    const size_t pixels = static_cast<size_t>(settings.width) * settings.height;
    const size_t layers = restir_render_result_layer_count(result.get());
    for (size_t i = 0; i < layers; ++i) {
        const char* name = nullptr;
        uint32_t channels = 0;
        r = restir_render_result_layer(ctx.get(), result.get(), i, &name, &channels);
        if (r != RESTIR_OK) return fail("restir_render_result_layer", r, ctx.get());
        std::vector<float> data(pixels * channels);
        r = restir_render_result_copy_layer(ctx.get(), result.get(), name, data.data(),
                                            data.size());
        if (r != RESTIR_OK) return fail("restir_render_result_copy_layer", r, ctx.get());
        std::printf("layer %s %u", name, channels);
        for (uint32_t c = 0; c < channels; ++c) {
            double sum = 0.0;
            size_t finite = 0;
            for (size_t p = 0; p < pixels; ++p) {
                const float v = data[p * channels + c];
                if (v - v == 0.0f) {  // finite (depth is +infinity where nothing was hit)
                    sum += v;
                    ++finite;
                }
            }
            std::printf(" %.6f", finite ? sum / static_cast<double>(finite) : 0.0);
        }
        std::printf("\n");
    }

    r = restir_render_result_write_exr(ctx.get(), result.get(), argv[3]);
    if (r != RESTIR_OK) return fail("restir_render_result_write_exr", r, ctx.get());
    return 0;
}
