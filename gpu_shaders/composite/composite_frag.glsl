/* Composite: per-light Lambert shading times shadow visibility, plus ambient, times AO.
 *
 *   radiance = albedo * ao * (ambient + sum_i L_i * max(N.L_i, 0) * falloff_i * visibility_i)
 *
 * falloff is 1 for a sun, smoothstep(cos_outer, cos_inner, cos_angle) / d^2 for point
 * and spot lights (inverse-square), and max(cos_emit, 0) / d^2 for an area light (a one-sided
 * emitter facing L.direction; shadowed from its centre).  A light that casts no shadow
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
  vec3 n = normalize(texelFetch(g_normal, px, 0).xyz);
  vec3 albedo = texelFetch(g_albedo, px, 0).rgb;
  float ao = use_ao ? texture(ao_tex, uv).r : 1.0;

  vec3 irradiance = light_data.ambient.rgb;
  for (int i = 0; i < light_data.light_count; i++) {
    LightData L = light_data.lights[i];
    vec3 to_light;
    float falloff = 1.0;
    if (L.position.w == LIGHT_SUN) {
      to_light = -L.direction.xyz;
    }
    else {
      vec3 d = L.position.xyz - p.xyz;
      float dist2 = max(dot(d, d), 1e-8);
      to_light = d * inversesqrt(dist2);
      falloff = 1.0 / dist2;
      if (L.position.w == LIGHT_SPOT) {
        falloff *= smoothstep(L.direction.w, L.color.w, dot(-to_light, L.direction.xyz));
      }
      else if (L.position.w == LIGHT_AREA) {
        falloff *= max(dot(-to_light, L.direction.xyz), 0.0);
      }
    }
    float ndotl = max(dot(n, to_light), 0.0);
    float vis = (use_visibility && L.casts_shadow != 0.0) ? texelFetch(visibility, ivec3(px, i), 0).r : 1.0;
    irradiance += L.color.rgb * ndotl * falloff * vis;
  }
  out_color = vec4(albedo * ao * irradiance, 1.0);
}
