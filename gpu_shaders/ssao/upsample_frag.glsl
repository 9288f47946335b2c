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
 * Settings (push constants): ao_scale.
 */
#define UPSAMPLE_PLANE_PIXELS 2.0
#define UPSAMPLE_NORMAL_POWER 8.0
#define MIN_WEIGHT 1e-4

void main()
{
  ivec2 px = ivec2(gl_FragCoord.xy);
  vec4 world = texelFetch(g_position, px, 0);
  if (world.w == 0.0) {
    out_ao = 1.0;
    return;
  }
  int scale = ao_scale;
  ivec2 ao_size = textureSize(ao_low, 0);
  vec3 n_c = safe_normalize(texelFetch(g_normal, px, 0).xyz, vec3(0.0, 0.0, 1.0));
  float sigma = UPSAMPLE_PLANE_PIXELS * float(scale) / pixels_per_unit(to_view_point(world.xyz));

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
      ivec2 gt = gbuffer_texel(t, scale);
      vec4 tw = texelFetch(g_position, gt, 0);
      if (tw.w == 0.0) {
        continue;
      }
      vec3 n_t = safe_normalize(texelFetch(g_normal, gt, 0).xyz, n_c);
      float edge = edge_weight(world.xyz, n_c, tw.xyz, n_t, sigma, UPSAMPLE_NORMAL_POWER);
      float bilinear = (i == 1 ? f.x : 1.0 - f.x) * (j == 1 ? f.y : 1.0 - f.y);
      float a = texelFetch(ao_low, t, 0).r;
      sum += edge * bilinear * a;
      weight_sum += edge * bilinear;
      if (edge > best_w) {
        best_w = edge;
        best_ao = a;
      }
    }
  }
  out_ao = (weight_sum > MIN_WEIGHT) ? sum / weight_sum : best_ao;
}
