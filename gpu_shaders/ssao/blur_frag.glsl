/* SSAO blur: average the raw AO over one noise tile, optionally edge-aware.
 *
 * The rotation noise repeats every noise-side AO pixels and `blur_side` is that side (at
 * least 2), so the box (offsets -side/2 .. side/2 - 1; the original's "radius 2" 4x4 box
 * for the default 4x4 noise) sums every rotation once and cancels the banding on flat
 * surfaces.
 *
 * BOX (the original): every tap counts, background included, so AO bleeds across
 * silhouettes (a light or dark halo around objects).
 * BILATERAL (define): a tap counts with weight
 *   w_plane  = exp(-(d / sigma)^2), d = distance of the tap's surface point from the
 *              centre's tangent plane, sigma = BILATERAL_PLANE_PIXELS pixel footprints
 *              at the centre's depth (scale-free, and a tilted floor stays one surface)
 *   w_normal = max(N_c . N_t, 0)^BILATERAL_NORMAL_POWER  (creases separate)
 * and background taps not at all, so the average never mixes surfaces across a depth
 * discontinuity.  The centre always has weight 1, so the sum is never empty.
 *
 * Settings (push constants): ao_scale, blur_side.
 */
#define BILATERAL_PLANE_PIXELS 2.0
#define BILATERAL_NORMAL_POWER 8.0

void main()
{
  ivec2 px = ivec2(gl_FragCoord.xy);
  int scale = ao_scale;
  int side = max(blur_side, 1);
  ivec2 ao_size = textureSize(ao_raw, 0);
  ivec2 g_px = gbuffer_texel(px, scale);
  vec4 world = texelFetch(g_position, g_px, 0);
  if (world.w == 0.0) {
    out_ao = 1.0;
    return;
  }
#ifdef BILATERAL
  vec3 n_c = safe_normalize(texelFetch(g_normal, g_px, 0).xyz, vec3(0.0, 0.0, 1.0));
  vec3 p_view = to_view_point(world.xyz);
  float sigma = BILATERAL_PLANE_PIXELS * float(scale) / pixels_per_unit(p_view);
#endif
  float sum = 0.0;
  float weight_sum = 0.0;
  for (int dy = -side / 2; dy < side - side / 2; dy++) {
    for (int dx = -side / 2; dx < side - side / 2; dx++) {
      ivec2 q = px + ivec2(dx, dy);
      if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, ao_size))) {
        continue;
      }
      float w = 1.0;
#ifdef BILATERAL
      ivec2 gq = gbuffer_texel(q, scale);
      vec4 qw = texelFetch(g_position, gq, 0);
      if (qw.w == 0.0) {
        continue;
      }
      vec3 n_q = safe_normalize(texelFetch(g_normal, gq, 0).xyz, n_c);
      w = edge_weight(world.xyz, n_c, qw.xyz, n_q, sigma, BILATERAL_NORMAL_POWER);
#endif
      sum += w * texelFetch(ao_raw, q, 0).r;
      weight_sum += w;
    }
  }
  out_ao = clamp((weight_sum > 0.0) ? sum / weight_sum : texelFetch(ao_raw, px, 0).r, 0.0, 1.0);
}
