/* SSAO upsampling (half-resolution mode): joint bilateral upsampling to full resolution.
 *
 * Half-resolution AO pixel q stands for G-buffer texel 2q (see ssao_common), so a
 * full-resolution pixel px sits at q = px / 2 in AO texel units.  Its four nearest AO
 * texels are weighted bilinearly and, like the bilateral blur, by how close their
 * surface point lies to this pixel's tangent plane and how similar their normal is:
 * AO does not leak across silhouettes the way plain bilinear filtering in the composite
 * would.  If every tap is rejected (a thin feature seen only at full resolution) the
 * best-matching tap is used regardless of its bilinear weight.
 *
 * Inputs: this pixel's depth and normal from the G-buffer, and per tap one texel of the
 * packed AO texture (AO, distance, normal; see ssao_common).
 *
 * Settings (push constants): ao_scale.
 */
#define UPSAMPLE_PLANE_PIXELS 2.0
#define MIN_WEIGHT 1e-4

void main()
{
  ivec2 px = ivec2(gl_FragCoord.xy);
  float depth = texelFetch(g_depth, px, 0).r;
  if (is_background(depth)) {
    out_ao = 1.0;
    return;
  }
  int scale = ao_scale;
  ivec2 ao_size = textureSize(ao_low, 0);
  vec3 p = view_point_from_depth(vec2(px) + 0.5, depth);
  vec3 n_c = safe_normalize(to_view_dir(texelFetch(g_normal, px, 0).xyz), vec3(0.0, 0.0, 1.0));
  float sigma = UPSAMPLE_PLANE_PIXELS * float(scale) / pixels_per_unit(p);

  vec2 q = vec2(px) / float(scale);
  ivec2 base = ivec2(floor(q));
  vec2 f = q - vec2(base);
  float sum = 0.0;
  float weight_sum = 0.0;
  float best_w = -1.0;
  float best_ao = 1.0;
  for (int j = 0; j < 2; j++) {
    for (int i = 0; i < 2; i++) {
      ivec2 t = clamp(base + ivec2(i, j), ivec2(0), ao_size - 1);
      vec4 tap = texelFetch(ao_low, t, 0);
      vec3 p_t = view_point_from_z(vec2(gbuffer_texel(t, scale)) + 0.5, -tap.y);
      /* a select, not an early exit (see horizon_frag's tap_horizon): background taps weigh 0 */
      float edge = (tap.y != 0.0) ? edge_weight(p, n_c, p_t, oct_decode(tap.zw), sigma) : -1.0;
      float bilinear = (i == 1 ? f.x : 1.0 - f.x) * (j == 1 ? f.y : 1.0 - f.y);
      float w = max(edge, 0.0) * bilinear;
      sum += w * tap.x;
      weight_sum += w;
      if (edge > best_w) {
        best_w = edge;
        best_ao = tap.x;
      }
    }
  }
  out_ao = (weight_sum > MIN_WEIGHT) ? sum / weight_sum : best_ao;
}
