/* Shadow and AO factor in one pass (the overlay's frames while the view moves, Renderer.render(color=False)):
 * the composite (composite_frag.glsl) and the composite without visibility and AO, per pixel, and
 *
 *   factor = lum(composite) / lum(composite without visibility and AO)
 *
 * as factor_frag.glsl divides the two pictures: 1 off surfaces, on holdouts and where the lit-only pixel is
 * black.  One pass instead of two composites and a division; the same lighting (composite/lighting_lib.glsl).
 * Push constants and samplers: the composite's (PUSH_CONSTANTS in passes/composite.py).
 */
const vec3 LUMA = vec3(0.2126, 0.7152, 0.0722); /* Rec.709 */

void main()
{
  ivec2 px = ivec2(gl_FragCoord.xy);
  vec4 p = texelFetch(g_position, px, 0);
  vec4 nw = texelFetch(g_normal, px, 0);
  int surface = int(round(nw.w));
  if (p.w == 0.0 || surface == SURFACE_HOLDOUT) {
    out_factor = vec4(1.0, 0.0, 0.0, 1.0);
    return;
  }
  vec3 n = normalize(nw.xyz);
  vec3 albedo = texelFetch(g_albedo, px, 0).rgb;
  float ao = use_ao ? texture(ao_tex, uv).r : 1.0;

  vec3 plain = light_data.ambient.rgb;
  vec3 shaded = plain;
  for (int i = 0; i < light_data.light_count; i++) {
    LightData L = light_data.lights[i];
    float vis = (use_visibility && L.casts_shadow != 0.0) ? texelFetch(visibility, ivec3(px, i), 0).r : 1.0;
    vec3 e = light_irradiance(L, p.xyz, n);
    plain += e;
    shaded += e * vis;
  }
  vec3 emitted = (surface > 0 && surface < MAX_EMITTERS) ? emission_data.emission[surface].rgb : vec3(0.0);
  float lit = dot(albedo * plain + emitted, LUMA);
  float f = (lit <= 1e-6) ? 1.0 : clamp(dot(albedo * ao * shaded + emitted, LUMA) / lit, 0.0, 1.0);
  out_factor = vec4(f, 0.0, 0.0, 1.0);
}
