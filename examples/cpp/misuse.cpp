// Calls the C API wrongly on purpose and checks that each misuse returns its code and a
// message, never crashes. Exits 0 when every check passes.

#include <restir.h>

#include <cstdio>
#include <cstring>
#include <vector>

namespace {

int failures = 0;

void expect(const char* what, restir_result got, restir_result want, const restir_context* ctx,
            const char* message_part) {
    const char* message = ctx ? restir_context_last_error(ctx) : "";
    const bool ok = got == want && (!message_part || std::strstr(message, message_part));
    std::printf("%s %s: %s (%s)\n", ok ? "ok  " : "FAIL", what, restir_result_name(got), message);
    if (!ok) {
        std::printf("     expected %s with a message containing \"%s\"\n",
                    restir_result_name(want), message_part ? message_part : "");
        ++failures;
    }
}

}  // namespace

int main() {
    expect("context_new(NULL)", restir_context_new(nullptr), RESTIR_NULL_ARGUMENT, nullptr,
           nullptr);
    restir_context* ctx = nullptr;
    if (restir_context_new(&ctx) != RESTIR_OK) return 1;

    restir_scene* scene = nullptr;
    expect("missing file", restir_scene_load_file(ctx, "does-not-exist.gltf", &scene),
           RESTIR_IO_ERROR, ctx, "does-not-exist.gltf");
    const char junk[] = "not a gltf file";
    expect("unparsable buffer",
           restir_scene_load_memory(ctx, reinterpret_cast<const uint8_t*>(junk), sizeof junk,
                                    "junk", &scene),
           RESTIR_PARSE_ERROR, ctx, "junk");
    expect("NULL path", restir_scene_load_file(ctx, nullptr, &scene), RESTIR_NULL_ARGUMENT, ctx,
           "path");
    if (scene != nullptr) {
        std::printf("FAIL out_scene written on failure\n");
        ++failures;
    }

    const float positions[] = {-1, 0, -1, 1, 0, -1, 1, 0, 1};
    const uint32_t bad_indices[] = {0, 1, 3};
    restir_material material;
    restir_material_init(&material, sizeof material);
    material.base_color[0] = material.base_color[1] = material.base_color[2] = 0.5f;
    material.metallic = 0.0f;
    material.emissive[0] = material.emissive[1] = material.emissive[2] = 1.0f;
    material.double_sided = 1;
    restir_scene_desc desc = {};
    desc.struct_size = sizeof desc;
    desc.material_struct_size = sizeof material;
    desc.positions = positions;
    desc.vertex_count = 3;
    desc.indices = bad_indices;
    desc.triangle_count = 1;
    desc.materials = &material;
    desc.material_count = 1;
    expect("index out of range", restir_scene_from_arrays(ctx, &desc, &scene),
           RESTIR_INVALID_ARGUMENT, ctx, "vertex 3");
    const uint32_t indices[] = {0, 2, 1};
    desc.indices = indices;
    desc.material_struct_size = 0;
    expect("material stride unset", restir_scene_from_arrays(ctx, &desc, &scene),
           RESTIR_INVALID_ARGUMENT, ctx, "material_struct_size is 0");
    desc.material_struct_size = sizeof material;
    material.alpha_mode = 9;
    expect("unknown alpha mode", restir_scene_from_arrays(ctx, &desc, &scene),
           RESTIR_INVALID_ARGUMENT, ctx, "alpha_mode 9");
    material.alpha_mode = RESTIR_ALPHA_OPAQUE;
    restir_scene_desc newer = desc;
    newer.struct_size = sizeof desc + 8;
    expect("scene desc from a newer header", restir_scene_from_arrays(ctx, &newer, &scene),
           RESTIR_UNSUPPORTED, ctx, "newer");
    if (restir_scene_from_arrays(ctx, &desc, &scene) != RESTIR_OK) return 1;

    restir_render_settings settings;
    restir_render_settings_default(&settings);
    settings.width = 4;
    settings.height = 3;
    settings.spp = 1;
    std::vector<float> small(4 * 3 * 4 - 1);
    expect("buffer too small",
           restir_render_to_buffer(ctx, scene, &settings, small.data(), small.size(), nullptr,
                                   nullptr),
           RESTIR_BUFFER_TOO_SMALL, ctx, "47 floats");
    std::vector<float> rgba(4 * 3 * 4);
    expect("NULL buffer",
           restir_render_to_buffer(ctx, scene, &settings, nullptr, rgba.size(), nullptr, nullptr),
           RESTIR_NULL_ARGUMENT, ctx, "rgba");
    expect("NULL scene",
           restir_render_to_buffer(ctx, nullptr, &settings, rgba.data(), rgba.size(), nullptr,
                                   nullptr),
           RESTIR_NULL_ARGUMENT, ctx, "scene");
    restir_render_settings zero = settings;
    zero.width = 0;
    expect("zero width",
           restir_render_to_buffer(ctx, scene, &zero, rgba.data(), rgba.size(), nullptr, nullptr),
           RESTIR_INVALID_ARGUMENT, ctx, "width 0");
    restir_render_settings old = settings;
    old.struct_size = 12;
    expect("struct_size too small",
           restir_render_to_buffer(ctx, scene, &old, rgba.data(), rgba.size(), nullptr, nullptr),
           RESTIR_INVALID_ARGUMENT, ctx, "struct_size 12");
    restir_render_settings current;
    restir_render_settings_init(&current, sizeof current);
    current.width = 4;
    current.height = 3;
    current.spp = 1;
    restir_render_settings newer_settings = current;
    newer_settings.struct_size = sizeof current + 8;
    expect("settings from a newer header",
           restir_render_to_buffer(ctx, scene, &newer_settings, rgba.data(), rgba.size(), nullptr,
                                   nullptr),
           RESTIR_UNSUPPORTED, ctx, "newer");
    expect("settings_init from a newer header",
           restir_render_settings_init(&newer_settings, sizeof current + 8), RESTIR_UNSUPPORTED,
           nullptr, nullptr);
    // The environment light and emitter sampling (version 4 of the settings).
    const float sky[3] = {0.2f, 0.3f, 0.4f};
    restir_render_settings lit = current;
    const auto render_lit = [&] {
        return restir_render_to_buffer(ctx, scene, &lit, rgba.data(), rgba.size(), nullptr,
                                       nullptr);
    };
    lit.env = "sky.exr";
    lit.background = sky;
    expect("env and background", render_lit(), RESTIR_INVALID_ARGUMENT, ctx, "both set");
    lit.env = "does-not-exist.hdr";
    lit.background = nullptr;
    expect("missing env map", render_lit(), RESTIR_IO_ERROR, ctx, "does-not-exist.hdr");
    lit.env = nullptr;
    lit.env_strength = 2.0f;
    expect("env strength without a map", render_lit(), RESTIR_INVALID_ARGUMENT, ctx,
           "settings.env is NULL");
    lit = current;
    lit.emitter_sampling = 5;
    expect("unknown emitter sampling", render_lit(), RESTIR_INVALID_ARGUMENT, ctx,
           "emitter_sampling 5");
    lit.emitter_sampling = RESTIR_EMITTER_SAMPLING_UNIFORM;
    lit.background = sky;
    expect("a background with uniform emitter sampling", render_lit(), RESTIR_OK, ctx, "");
    restir_di_settings di;
    restir_di_settings_init(&di, sizeof di);
    di.m_cap = -1.0f;
    current.restir_di = &di;
    current.integrator = RESTIR_INTEGRATOR_RESTIR_DI;
    restir_render_result* result = nullptr;
    expect("negative M cap",
           restir_render(ctx, scene, &current, nullptr, nullptr, &result),
           RESTIR_INVALID_ARGUMENT, ctx, "m_cap");
    restir_di_settings_init(&di, sizeof di);  // valid options again
    current.aovs = "albedo,bogus";
    expect("unknown AOV", restir_render(ctx, scene, &current, nullptr, nullptr, &result),
           RESTIR_INVALID_ARGUMENT, ctx, "bogus");
    current.aovs = "albedo";
    expect("AOVs into an RGBA buffer",
           restir_render_to_buffer(ctx, scene, &current, rgba.data(), rgba.size(), nullptr,
                                   nullptr),
           RESTIR_INVALID_ARGUMENT, ctx, "restir_render");
    if (result != nullptr) {
        std::printf("FAIL out_result written on failure\n");
        ++failures;
    }
    expect("valid restir_render", restir_render(ctx, scene, &current, nullptr, nullptr, &result),
           RESTIR_OK, ctx, "");
    float albedo[4 * 3 * 3];
    expect("unknown layer",
           restir_render_result_copy_layer(ctx, result, "depth", albedo, 4 * 3 * 3),
           RESTIR_INVALID_ARGUMENT, ctx, "color, albedo");
    expect("layer buffer too small",
           restir_render_result_copy_layer(ctx, result, "albedo", albedo, 4 * 3 * 3 - 1),
           RESTIR_BUFFER_TOO_SMALL, ctx, "35 floats");
    restir_render_stats stats = {};
    stats.struct_size = sizeof stats + 8;
    expect("stats from a newer header", restir_render_result_stats(ctx, result, &stats),
           RESTIR_UNSUPPORTED, ctx, "newer");
    restir_render_result_free(result);
    restir_render_result_free(nullptr);
    expect("NULL context",
           restir_render_to_buffer(nullptr, scene, &settings, rgba.data(), rgba.size(), nullptr,
                                   nullptr),
           RESTIR_NULL_ARGUMENT, nullptr, nullptr);
    expect("valid render",
           restir_render_to_buffer(ctx, scene, &settings, rgba.data(), rgba.size(), nullptr,
                                   nullptr),
           RESTIR_OK, ctx, "");
    if (std::strcmp(restir_result_name(12345), "RESTIR_UNKNOWN_RESULT") != 0) ++failures;

    restir_scene_free(scene);
    restir_scene_free(nullptr);
    restir_context_free(ctx);
    restir_context_free(nullptr);
    std::printf("%d failure(s)\n", failures);
    return failures == 0 ? 0 : 1;
}
