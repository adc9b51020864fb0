// Builds a scene from arrays (a grey floor quad lit by an emissive quad above it, and a spot
// light), renders it into a float buffer and to an OpenEXR file.
//
//   from_arrays OUT.exr [WIDTH HEIGHT SPP SEED]

#include <restir.h>

#include <cstdio>
#include <cstdlib>
#include <memory>
#include <vector>

namespace {

struct ContextDeleter {
    void operator()(restir_context* ctx) const { restir_context_free(ctx); }
};
struct SceneDeleter {
    void operator()(restir_scene* scene) const { restir_scene_free(scene); }
};
using Context = std::unique_ptr<restir_context, ContextDeleter>;
using Scene = std::unique_ptr<restir_scene, SceneDeleter>;

int fail(const char* what, restir_result r, const restir_context* ctx) {
    std::fprintf(stderr, "from_arrays: %s: %s: %s\n", what, restir_result_name(r),
                 ctx ? restir_context_last_error(ctx) : "");
    return 1;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 2 && argc != 6) {
        std::fprintf(stderr, "usage: %s OUT.exr [WIDTH HEIGHT SPP SEED]\n", argv[0]);
        return 2;
    }
    restir_render_settings settings;
    restir_render_settings_init(&settings, sizeof settings);
    settings.width = 32;
    settings.height = 24;
    settings.spp = 2;
    if (argc == 6) {
        settings.width = static_cast<uint32_t>(std::strtoul(argv[2], nullptr, 10));
        settings.height = static_cast<uint32_t>(std::strtoul(argv[3], nullptr, 10));
        settings.spp = static_cast<uint32_t>(std::strtoul(argv[4], nullptr, 10));
        settings.seed = std::strtoull(argv[5], nullptr, 10);
    }

    // Floor: y = 0, [-1, 1]^2, facing up. Light: y = 1.5, [-0.25, 0.25]^2, facing down.
    const std::vector<float> positions = {
        -1.0f, 0.0f, -1.0f,   1.0f, 0.0f, -1.0f,   1.0f, 0.0f, 1.0f,   -1.0f, 0.0f, 1.0f,
        -0.25f, 1.5f, -0.25f, 0.25f, 1.5f, -0.25f, 0.25f, 1.5f, 0.25f, -0.25f, 1.5f, 0.25f,
    };
    const std::vector<uint32_t> indices = {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7};
    const std::vector<uint32_t> material_indices = {0, 0, 1, 1};
    // Materials start from glTF's defaults (opaque, single-sided), then set what differs.
    restir_material floor, light;
    restir_material_init(&floor, sizeof floor);
    restir_material_init(&light, sizeof light);
    floor.base_color[0] = floor.base_color[1] = floor.base_color[2] = 0.8f;
    floor.metallic = 0.0f;
    floor.roughness = 0.9f;
    light.base_color[0] = light.base_color[1] = light.base_color[2] = 0.0f;
    light.metallic = 0.0f;
    light.emissive[0] = 10.0f;
    light.emissive[1] = 9.0f;
    light.emissive[2] = 8.0f;
    const std::vector<restir_material> materials = {floor, light};
    restir_punctual_light spot = {};
    spot.kind = RESTIR_LIGHT_SPOT;
    spot.intensity[0] = 2.0f;
    spot.intensity[1] = 1.0f;
    spot.intensity[2] = 0.5f;
    spot.position[0] = 0.6f;
    spot.position[1] = 1.0f;
    spot.direction[1] = -1.0f;
    spot.inner_cone_angle = 0.2f;
    spot.outer_cone_angle = 0.5f;
    const restir_camera camera = {{0.0f, 2.0f, 2.5f}, {0.0f, 0.3f, 0.0f}, {0.0f, 1.0f, 0.0f}, 0.9f};

    restir_scene_desc desc = {};
    desc.struct_size = sizeof(desc);
    desc.positions = positions.data();
    desc.vertex_count = positions.size() / 3;
    desc.indices = indices.data();
    desc.triangle_count = indices.size() / 3;
    desc.material_indices = material_indices.data();
    desc.materials = materials.data();
    desc.material_count = materials.size();
    desc.lights = &spot;
    desc.light_count = 1;
    desc.camera = &camera;
    desc.material_struct_size = sizeof(restir_material);

    restir_context* raw_ctx = nullptr;
    restir_result r = restir_context_new(&raw_ctx);
    if (r != RESTIR_OK) return fail("restir_context_new", r, nullptr);
    Context ctx(raw_ctx);

    restir_scene* raw_scene = nullptr;
    r = restir_scene_from_arrays(ctx.get(), &desc, &raw_scene);
    if (r != RESTIR_OK) return fail("restir_scene_from_arrays", r, ctx.get());
    Scene scene(raw_scene);

    std::vector<float> rgba(static_cast<size_t>(settings.width) * settings.height * 4);
    r = restir_render_to_buffer(ctx.get(), scene.get(), &settings, rgba.data(), rgba.size(),
                                nullptr, nullptr);
    if (r != RESTIR_OK) return fail("restir_render_to_buffer", r, ctx.get());
    double mean[3] = {0.0, 0.0, 0.0};
    for (size_t i = 0; i < rgba.size(); i += 4) {
        for (int c = 0; c < 3; ++c) mean[c] += rgba[i + c];
    }
    const double pixels = static_cast<double>(rgba.size() / 4);
    std::printf("mean radiance %.6f %.6f %.6f\n", mean[0] / pixels, mean[1] / pixels,
                mean[2] / pixels);

    r = restir_render_to_exr(ctx.get(), scene.get(), &settings, argv[1], nullptr, nullptr);
    if (r != RESTIR_OK) return fail("restir_render_to_exr", r, ctx.get());
    return 0;
}
