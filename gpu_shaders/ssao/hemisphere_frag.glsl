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
 * Cost per sample (the loop is what the pass costs): the sample's clip position is the
 * pixel's clip position plus a 4x3 matrix (projection x tangent frame x radius) times the
 * kernel entry, its view z one dot product; the surface there is one depth fetch (see
 * ssao_common).  The same sums as projecting P + TBN k radius, to float rounding.
 *
 * Interleaved sampling (`interleave` 1): the pixel in slot b = (x & 1) + 2 (y & 1) of its
 * 2x2 block takes kernel entries b, b + 4, b + 8, ...: a quarter of the kernel each, all
 * lengths alike (the ramp is spread over every slot), and the block together evaluates
 * the whole kernel.  The blur, whose window covers whole blocks, recombines them.
 *
 * Writes `out_ao` (the raw AO) and `out_packed` (see ssao_common).
 * Settings (push constants): ao_scale, kernel_size, interleave, noise_side, radius, bias.
 */
void main()
{
  ivec2 ao_px = ivec2(gl_FragCoord.xy);
  ivec2 g_px = gbuffer_texel(ao_px, ao_scale);
  float depth = texelFetch(g_depth, g_px, 0).r;
  if (is_background(depth)) {
    out_ao = 1.0; /* background: nothing to occlude */
    out_packed = PACKED_BACKGROUND;
    return;
  }
  vec3 p = view_point_from_depth(vec2(g_px) + 0.5, depth);
  vec3 n = safe_normalize(to_view_dir(texelFetch(g_normal, g_px, 0).xyz), view_vector(p));

  /* tangent frame from the tiled rotation vector (Gram-Schmidt); a rotation vector
   * parallel to the normal would give no tangent: pick any perpendicular then */
  vec3 rnd = vec3(texelFetch(noise_tex, ao_px % noise_side, 0).xy, 0.0);
  vec3 t = rnd - n * dot(rnd, n);
  if (dot(t, t) < 1e-8) {
    t = (abs(n.x) < 0.9) ? vec3(1.0, 0.0, 0.0) - n * n.x : vec3(0.0, 1.0, 0.0) - n * n.y;
  }
  t = normalize(t);
  mat3 tbn = mat3(t, cross(n, t), n) * radius;
  /* S = P + tbn k: clip(S) = clip(P) + to_clip k, view z(S) = P.z + dot(z_row, k) */
  mat4 P = view_data.proj;
  vec4 clip_p = P * vec4(p, 1.0);
  mat3x4 to_clip = mat3x4(P * vec4(tbn[0], 0.0), P * vec4(tbn[1], 0.0), P * vec4(tbn[2], 0.0));
  vec3 z_row = vec3(tbn[0].z, tbn[1].z, tbn[2].z);
  ivec2 hi = ivec2(view_data.size.xy) - 1;

  int first = 0;
  int stride = 1;
  if (interleave != 0 && kernel_size >= 4) {
    first = (ao_px.x & 1) + 2 * (ao_px.y & 1);
    stride = 4;
  }
  float occlusion = 0.0;
  float count = 0.0;
  for (int i = first; i < kernel_size; i += stride) {
    count += 1.0;
    /* every test a select, no early exit (see horizon_frag's tap_horizon): 20 % faster */
    vec3 k = kernel_data.samples[i].xyz;
    vec4 clip = clip_p + to_clip * k;
    bool seen = clip.w > 0.0; /* not behind the camera */
    vec2 ndc = clip.xy / (seen ? clip.w : 1.0);
    seen = seen && all(lessThanEqual(abs(ndc), vec2(1.0))); /* on screen */
    ivec2 spx = clamp(ivec2((clamp(ndc, -1.0, 1.0) * 0.5 + 0.5) * view_data.size.xy), ivec2(0), hi);
    float stored = texelFetch(g_depth, spx, 0).r;
    float stored_z = view_z_from_depth(stored);
    float s_z = p.z + dot(z_row, k);
    bool in_range = abs(p.z - stored_z) < radius;
    occlusion += (seen && !is_background(stored) && in_range && stored_z >= s_z + bias) ? 1.0 : 0.0;
  }
  float ao = clamp(1.0 - occlusion / max(count, 1.0), 0.0, 1.0);
  out_ao = ao;
  out_packed = pack_ao(ao, p, n);
}
