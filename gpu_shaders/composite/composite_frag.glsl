/* Composite: per-light Lambert shading times shadow visibility, plus ambient, times AO, plus emission.
 *
 *   radiance = albedo * ao * (ambient + sum_i light_irradiance_i * visibility_i) + emission
 *
 * light_irradiance (composite/lighting_lib.glsl) is L_i * max(N.L_i, 0) * falloff_i for a sun, a
 * point or a spot light, and the exact integral over the emitter for an area light.  A light that casts no shadow
 * (casts_shadow == 0) ignores its visibility layer.  visibility comes from the shadow technique as one
 * screen-sized layer per light (1 = lit); ao from the AO technique (1 = unoccluded).
 * Without a technique both are 1: the bare lit render every benchmark compares against.
 * Output is linear; conversion to the display (sRGB) happens when the image is written.
 * Settings (push constants, see PUSH_CONSTANTS in passes/composite.py): use_visibility,
 * use_ao, background.
 */
void main()
{
  ivec2 px = ivec2(gl_FragCoord.xy);
  vec4 p = texelFetch(g_position, px, 0);
  if (p.w == 0.0) {
    out_color = vec4(background, 0.0);
    return;
  }
  vec4 nw = texelFetch(g_normal, px, 0);
  int surface = int(round(nw.w));
  if (surface == SURFACE_HOLDOUT) {
    out_color = vec4(0.0, 0.0, 0.0, -1.0); /* a holdout: alpha 0 in every output, marked -1 (Frame.color) */
    return;
  }
  vec3 n = normalize(nw.xyz);
  vec3 albedo = texelFetch(g_albedo, px, 0).rgb;
  float ao = use_ao ? texture(ao_tex, uv).r : 1.0;

  vec3 irradiance = light_data.ambient.rgb;
  for (int i = 0; i < light_data.light_count; i++) {
    LightData L = light_data.lights[i];
    float vis = (use_visibility && L.casts_shadow != 0.0) ? texelFetch(visibility, ivec3(px, i), 0).r : 1.0;
    irradiance += light_irradiance(L, p.xyz, n) * vis;
  }
  vec3 emitted = (surface > 0 && surface < MAX_EMITTERS) ? emission_data.emission[surface].rgb : vec3(0.0);
  out_color = vec4(albedo * ao * irradiance + emitted, 1.0); /* emission is not shadowed nor occluded */
}
