/* SSAO, hemisphere mode: the original project's normal-oriented hemisphere kernel.
 *
 * Per pixel: view-space position P and normal N from the G-buffer; a random rotation
 * vector from the tiled noise texture (indexed by AO pixel modulo its side) turns the
 * kernel about N (Gram-Schmidt gives the tangent frame), so neighbouring pixels use
 * differently rotated kernels and the blur pass averages the banding away.  Each kernel
 * sample S = P + TBN * k * radius is projected to the screen; the stored surface there
 * occludes S when it is nearer the camera than S by more than `bias` (the original's
 * depth epsilon, against self-occlusion on flat and curved surfaces).  The range check
 * (the original's first form, abs(P.z - stored z) < radius) drops occluders further than
 * the radius away in depth, so a background object does not darken a silhouette in front
 * of it, nor a foreground object the floor seen past its silhouette (the halo).  Its
 * later smoothstep(0, 1, radius / |dz|) form still gives half weight at twice the radius:
 * that halo cost 0.03 - 0.13 of correlation with the ray-traced reference here.
 *
 *   ao = 1 - sum(occluded_i * in_range_i) / kernel_size       (1 = open)
 *
 * Samples that project off screen or onto the background count as open: nothing known
 * is there.  The kernel (std140 vec4 array, KERNEL_LIMIT entries) is built once on the
 * CPU from a seeded RNG; its scale grows quadratically with the index, so more samples
 * lie near P where occlusion matters most.
 *
 * Settings (push constants): ao_scale, kernel_size, noise_side, radius, bias.
 */
void main()
{
  ivec2 ao_px = ivec2(gl_FragCoord.xy);
  ivec2 g_px = gbuffer_texel(ao_px, ao_scale);
  vec4 world = texelFetch(g_position, g_px, 0);
  if (world.w == 0.0) {
    out_ao = 1.0; /* background: nothing to occlude */
    return;
  }
  vec3 p = to_view_point(world.xyz);
  vec3 n = safe_normalize(to_view_dir(texelFetch(g_normal, g_px, 0).xyz), view_vector(p));

  /* tangent frame from the tiled rotation vector (Gram-Schmidt); a rotation vector
   * parallel to the normal would give no tangent: pick any perpendicular then */
  vec3 rnd = vec3(texelFetch(noise_tex, ao_px % noise_side, 0).xy, 0.0);
  vec3 t = rnd - n * dot(rnd, n);
  if (dot(t, t) < 1e-8) {
    t = (abs(n.x) < 0.9) ? vec3(1.0, 0.0, 0.0) - n * n.x : vec3(0.0, 1.0, 0.0) - n * n.y;
  }
  t = normalize(t);
  mat3 tbn = mat3(t, cross(n, t), n);

  float occlusion = 0.0;
  for (int i = 0; i < kernel_size; i++) {
    vec3 s = p + tbn * kernel_data.samples[i].xyz * radius;
    vec4 clip = view_data.proj * vec4(s, 1.0);
    if (clip.w <= 0.0) {
      continue; /* behind the camera */
    }
    vec2 ndc = clip.xy / clip.w;
    if (any(greaterThan(abs(ndc), vec2(1.0)))) {
      continue; /* off screen */
    }
    ivec2 spx = clamp(ivec2((ndc * 0.5 + 0.5) * view_data.size.xy), ivec2(0), ivec2(view_data.size.xy) - 1);
    vec4 stored = texelFetch(g_position, spx, 0);
    if (stored.w == 0.0) {
      continue; /* background */
    }
    float stored_z = to_view_point(stored.xyz).z;
    bool in_range = abs(p.z - stored_z) < radius;
    occlusion += (in_range && stored_z >= s.z + bias) ? 1.0 : 0.0;
  }
  out_ao = clamp(1.0 - occlusion / float(kernel_size), 0.0, 1.0);
}
