/* SSAO blur: average the raw AO over one noise tile, optionally edge-aware.
 *
 * The rotation noise repeats every noise-side AO pixels and `blur_side` is that side (at
 * least 2, and even with interleaved sampling so the window covers whole 2x2 blocks), so
 * the window (offsets -side/2 .. side/2 - 1; the original's "radius 2" 4x4 box for the
 * default 4x4 noise) sums every rotation once and cancels the banding on flat surfaces.
 *
 * Separable (the default): two 1-D passes of `blur_side` taps, along x (`blur_axis` 0)
 * then y (1), instead of one 2-D pass of blur_side^2 taps.  BLUR_2D (define): the 2-D
 * window in one pass.
 *
 * BOX (the original): every tap counts, background included, so AO bleeds across
 * silhouettes (a light or dark halo around objects).  The box is separable exactly: the
 * taps inside the frame form a rectangle, so the 2-D mean is the mean of the row means.
 * BILATERAL (define): a tap counts with weight
 *   w_plane  = exp(-(d / sigma)^2), d = distance of the tap's surface point from the
 *              centre's tangent plane, sigma = BILATERAL_PLANE_PIXELS pixel footprints
 *              at the centre's depth (scale-free, and a tilted floor stays one surface)
 *   w_normal = max(N_c . N_t, 0)^8  (creases separate)
 * and background taps not at all, so the average never mixes surfaces across a depth
 * discontinuity.  The centre always has weight 1, so the sum is never empty.  Separated,
 * the second pass weighs the first pass's row means by the row centres' surfaces: on one
 * smooth surface that is the 2-D weighting; across an edge it can differ by what a row
 * mean carries over from the far side (the tests measure both against the oracle).
 *
 * Input `ao_in` and, with OUT_PACKED, the output are the packed AO texture (ssao_common):
 * every tap is one texel fetch.  Without OUT_PACKED the output is the AO alone.
 *
 * Settings (push constants): blur_side; blur_axis (separable passes); ao_scale (bilateral).
 */
#define BILATERAL_PLANE_PIXELS 2.0

#ifdef OUT_PACKED
#  define WRITE(ao, c) out_packed = vec4(ao, c.yzw)
#else
#  define WRITE(ao, c) out_ao = ao
#endif

void main()
{
  ivec2 px = ivec2(gl_FragCoord.xy);
  int side = max(blur_side, 1);
  ivec2 ao_size = textureSize(ao_in, 0);
  vec4 c = texelFetch(ao_in, px, 0);
#if defined(BILATERAL) || defined(BLUR_2D)
  bool background_open = true;
#else
  /* the box's first pass also averages background rows: the second pass's taps above or
   * below a silhouette are then the same row means the 2-D box adds up */
  bool background_open = blur_axis == 1;
#endif
  if (c.y == 0.0 && background_open) {
    WRITE(1.0, c); /* background: open */
    return;
  }
#ifdef BILATERAL
  int scale = ao_scale;
  vec3 p_c = view_point_from_z(vec2(gbuffer_texel(px, scale)) + 0.5, -c.y);
  vec3 n_c = oct_decode(c.zw);
  float sigma = BILATERAL_PLANE_PIXELS * float(scale) / pixels_per_unit(p_c);
#endif
#ifdef BLUR_2D
  ivec2 lo = ivec2(-side / 2);
  ivec2 hi = ivec2(side - side / 2);
#else
  ivec2 axis = (blur_axis == 0) ? ivec2(1, 0) : ivec2(0, 1);
  ivec2 lo = (-side / 2) * axis;
  ivec2 hi = ivec2(1) + (side - side / 2 - 1) * axis;
#endif
  float sum = 0.0;
  float weight_sum = 0.0;
  for (int dy = lo.y; dy < hi.y; dy++) {
    for (int dx = lo.x; dx < hi.x; dx++) {
      ivec2 q = px + ivec2(dx, dy);
      if (dx == 0 && dy == 0) {
        sum += c.x; /* the centre: its own plane and normal, weight 1 */
        weight_sum += 1.0;
        continue;
      }
      /* selects, not early exits (see horizon_frag's tap_horizon) */
      bool inside = all(greaterThanEqual(q, ivec2(0))) && all(lessThan(q, ao_size));
      vec4 t = texelFetch(ao_in, clamp(q, ivec2(0), ao_size - 1), 0);
      float w = inside ? 1.0 : 0.0;
#ifdef BILATERAL
      vec3 p_t = view_point_from_z(vec2(gbuffer_texel(q, scale)) + 0.5, -t.y);
      w = (t.y != 0.0) ? w * edge_weight(p_c, n_c, p_t, oct_decode(t.zw), sigma) : 0.0;
#endif
      sum += w * t.x;
      weight_sum += w;
    }
  }
  WRITE(clamp((weight_sum > 0.0) ? sum / weight_sum : c.x, 0.0, 1.0), c);
}
