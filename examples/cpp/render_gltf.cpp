// Loads a glTF scene, renders it with the path tracer and writes an OpenEXR file.
//
//   render_gltf SCENE.gltf OUT.exr [WIDTH HEIGHT SPP SEED]
//
// The image equals `restir render SCENE.gltf -o OUT.exr --width W --height H --spp N --seed S`.

#include <restir.h>

#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

namespace {

// Owns a context or a scene; frees it with the matching restir_*_free function.
struct ContextDeleter {
    void operator()(restir_context* ctx) const { restir_context_free(ctx); }
};
struct SceneDeleter {
    void operator()(restir_scene* scene) const { restir_scene_free(scene); }
};
using Context = std::unique_ptr<restir_context, ContextDeleter>;
using Scene = std::unique_ptr<restir_scene, SceneDeleter>;

int fail(const char* what, restir_result r, const restir_context* ctx) {
    std::fprintf(stderr, "render_gltf: %s: %s: %s\n", what, restir_result_name(r),
                 ctx ? restir_context_last_error(ctx) : "");
    return 1;
}

// Prints the progress on one line; never cancels.
int print_progress(void* user, float fraction) {
    auto* last = static_cast<int*>(user);
    int percent = static_cast<int>(fraction * 100.0f);
    if (percent != *last) {
        std::fprintf(stderr, "\r%3d%%", percent);
        *last = percent;
    }
    return 0;
}

bool parse_u32(const char* text, uint32_t* out) {
    char* end = nullptr;
    unsigned long v = std::strtoul(text, &end, 10);
    if (end == text || *end != '\0' || v > 0xffffffffUL) return false;
    *out = static_cast<uint32_t>(v);
    return true;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 3 && argc != 7) {
        std::fprintf(stderr, "usage: %s SCENE.gltf OUT.exr [WIDTH HEIGHT SPP SEED]\n", argv[0]);
        return 2;
    }
    restir_render_settings settings;
    restir_render_settings_init(&settings, sizeof settings);
    if (argc == 7) {
        uint32_t seed = 0;
        if (!parse_u32(argv[3], &settings.width) || !parse_u32(argv[4], &settings.height) ||
            !parse_u32(argv[5], &settings.spp) || !parse_u32(argv[6], &seed)) {
            std::fprintf(stderr, "render_gltf: WIDTH HEIGHT SPP SEED must be numbers\n");
            return 2;
        }
        settings.seed = seed;
    }

    restir_context* raw_ctx = nullptr;
    restir_result r = restir_context_new(&raw_ctx);
    if (r != RESTIR_OK) return fail("restir_context_new", r, nullptr);
    Context ctx(raw_ctx);

    restir_scene* raw_scene = nullptr;
    r = restir_scene_load_file(ctx.get(), argv[1], &raw_scene);
    if (r != RESTIR_OK) return fail(argv[1], r, ctx.get());
    Scene scene(raw_scene);

    int last_percent = -1;
    r = restir_render_to_exr(ctx.get(), scene.get(), &settings, argv[2], print_progress,
                             &last_percent);
    std::fprintf(stderr, "\n");
    if (r != RESTIR_OK) return fail("render", r, ctx.get());
    std::printf("restir %s: %s -> %s (%ux%u, %u spp)\n", restir_version(), argv[1], argv[2],
                settings.width, settings.height, settings.spp);
    return 0;
}
