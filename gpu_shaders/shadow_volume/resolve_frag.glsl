/* Shadow volumes, resolve: one light's z-fail count -> its visibility layer (1 = lit).
 *
 * A surface point is shadowed when any volume contains it, i.e. the count is non-zero.
 * Counts are sums of small integers in float32 (exact); COUNT_EPS (0.5, a define from
 * passes/shadow_volume/planning.py, whose debug picture tests counts the same way) absorbs nothing
 * but keeps the comparison away from 0.  Pixels without a surface are lit (unused).
 * Soft shadows add N passes, one per point of the light's shape (additive blending), each weighed by
 * that point's share of the light this pixel receives: G_k / sum_j G_j with G the
 * point's geometric term at the surface, cos_r for a sun's direction, cos_r / d^2 for a point or spot
 * light's sphere, cos_r cos_e / d^2 for an area light's emitter point (cos_r at the receiver, cos_e
 * at the emitter).  So the visibility is the share of the received light that arrives, what Cycles
 * shows: near a big area light its far points count for little (an unweighted share of the points
 * was off by up to 0.08 on the floor beside the light; weighed, 0.01).  `sample_index` -1 (hard shadows)
 * uses `weight` (1).  Soft shadows count PACK (4) samples into the channels of one RGBA32F target
 * (passes/shadow_volume/counting.py) and resolve them in one pass: `channels` samples from `sample_index`,
 * the total of the weights once for all of them.  Push constants and sample_data: passes/shadow_volume/interface.py.
 */

float geometric_term(vec3 x, vec3 n, vec4 point)
{
  if (sample_data.kind == SAMPLE_DIRECTION) {
    return max(dot(n, point.xyz), 0.0);
  }
  vec3 d = point.xyz - x;
  float dist2 = max(dot(d, d), 1e-12);
  vec3 l = d * inversesqrt(dist2);
  float g = max(dot(n, l), 0.0) / dist2;
  return (sample_data.kind == SAMPLE_AREA) ? g * max(-dot(l, sample_data.emit_axis.xyz), 0.0) : g;
}

void main()
{
  ivec2 px = ivec2(gl_FragCoord.xy);
  vec4 count = texelFetch(counts, px, 0);
  vec4 p = texelFetch(g_position, px, 0);
  bool surface = p.w != 0.0;
  /* lit[c]: sample (sample_index + c) reaches this pixel; no surface: lit (unused) */
  vec4 lit = surface ? vec4(lessThanEqual(abs(count), vec4(COUNT_EPS))) : vec4(1.0);
  float v = 0.0;
  float total = 0.0;
  vec3 n = vec3(0.0);
  if (sample_index >= 0 && surface) {
    n = normalize(texelFetch(g_normal, px, 0).xyz);
    for (int j = 0; j < sample_data.count; j++) {
      total += geometric_term(p.xyz, n, sample_data.points[j]);
    }
  }
  for (int c = 0; c < channels; c++) {
    /* a pixel no point reaches (all behind its horizon): the plain share, as the shading gives it 0 */
    float w = total > 0.0 ? geometric_term(p.xyz, n, sample_data.points[sample_index + c]) / total : weight;
    v += w * lit[c];
  }
  out_visibility = vec4(v, 0.0, 0.0, 1.0);
}
