/* A program built against the header of the release before the ReSTIR options, AOV layers,
 * render statistics and alpha materials were added (restir-0.1-before-options.h, a verbatim
 * copy): it must keep working, unchanged, against the current library. It renders the scene of
 * examples/cpp/from_arrays.cpp with that header's structs (settings of version 2, a scene
 * description and materials of version 1) to the EXR file named by its argument.
 *
 *   old_header OUT.exr
 */

#include "restir-0.1-before-options.h"

#include <stdio.h>
#include <stdlib.h>

static int fail(const char *what, restir_result r, const restir_context *ctx) {
    fprintf(stderr, "old_header: %s: %s: %s\n", what, restir_result_name(r),
            ctx ? restir_context_last_error(ctx) : "");
    return 1;
}

int main(int argc, char **argv) {
    if (argc != 2) {
        fprintf(stderr, "usage: %s OUT.exr\n", argv[0]);
        return 2;
    }
    restir_render_settings settings;
    restir_render_settings_default(&settings);
    if (settings.struct_size != sizeof settings) {
        fprintf(stderr, "old_header: restir_render_settings_default wrote struct_size %u, "
                        "this header's struct has %zu bytes\n",
                settings.struct_size, sizeof settings);
        return 1;
    }
    settings.width = 32;
    settings.height = 24;
    settings.spp = 2;

    static const float positions[] = {
        -1.0f,  0.0f, -1.0f,  1.0f,  0.0f, -1.0f, 1.0f,  0.0f, 1.0f,  -1.0f, 0.0f, 1.0f,
        -0.25f, 1.5f, -0.25f, 0.25f, 1.5f, -0.25f, 0.25f, 1.5f, 0.25f, -0.25f, 1.5f, 0.25f,
    };
    static const uint32_t indices[] = {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7};
    static const uint32_t material_indices[] = {0, 0, 1, 1};
    static const restir_material materials[] = {
        {{0.8f, 0.8f, 0.8f, 1.0f}, 0.0f, 0.9f, {0.0f, 0.0f, 0.0f}, 0},
        {{0.0f, 0.0f, 0.0f, 1.0f}, 0.0f, 1.0f, {10.0f, 9.0f, 8.0f}, 0},
    };
    restir_punctual_light spot = {0};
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

    restir_scene_desc desc = {0};
    desc.struct_size = sizeof desc;
    desc.positions = positions;
    desc.vertex_count = sizeof positions / sizeof positions[0] / 3;
    desc.indices = indices;
    desc.triangle_count = sizeof indices / sizeof indices[0] / 3;
    desc.material_indices = material_indices;
    desc.materials = materials;
    desc.material_count = 2;
    desc.lights = &spot;
    desc.light_count = 1;
    desc.camera = &camera;

    restir_context *ctx = NULL;
    restir_result r = restir_context_new(&ctx);
    if (r != RESTIR_OK) return fail("restir_context_new", r, NULL);
    restir_scene *scene = NULL;
    r = restir_scene_from_arrays(ctx, &desc, &scene);
    if (r != RESTIR_OK) {
        int code = fail("restir_scene_from_arrays", r, ctx);
        restir_context_free(ctx);
        return code;
    }
    size_t floats = (size_t)settings.width * settings.height * 4;
    float *rgba = malloc(floats * sizeof *rgba);
    int code = 0;
    r = restir_render_to_buffer(ctx, scene, &settings, rgba, floats, NULL, NULL);
    if (r != RESTIR_OK) {
        code = fail("restir_render_to_buffer", r, ctx);
    } else {
        r = restir_render_to_exr(ctx, scene, &settings, argv[1], NULL, NULL);
        if (r != RESTIR_OK) code = fail("restir_render_to_exr", r, ctx);
    }
    free(rgba);
    restir_scene_free(scene);
    restir_context_free(ctx);
    return code;
}
