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
    const restir_material material = {{0.5f, 0.5f, 0.5f, 1.0f}, 0.0f, 1.0f, {1, 1, 1}, 1};
    restir_scene_desc desc = {};
    desc.struct_size = sizeof desc;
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
