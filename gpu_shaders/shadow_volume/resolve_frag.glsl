/* Shadow volumes, resolve: one light's z-fail count -> its visibility layer (1 = lit).
 *
 * A surface point is shadowed when any volume contains it, i.e. the count is non-zero.
 * Counts are sums of small integers in float32 (exact); COUNT_EPS (0.5, a define from
 * passes/shadow_volume/planning.py, whose debug picture tests counts the same way) absorbs nothing
 * but keeps the comparison away from 0.  Pixels without a surface are lit (unused).
 * Soft shadows add N passes, one per point of the light's shape (additive blending), each weighed by
 * that point's share of the light this pixel receives (sample_weight): G_k / sum_j G_j with G the
 * point's geometric term at the surface, cos_r for a sun's direction, cos_r / d^2 for a point or spot
 * light's sphere, cos_r cos_e / d^2 for an area light's emitter point (cos_r at the receiver, cos_e
 * at the emitter).  So the visibility is the share of the received light that arrives, what Cycles
 * shows: near a big area light its far points count for little (an unweighted share of the points
 * was off by up to 0.08 on the floor beside the light; weighed, 0.01).  `sample_index` -1 (hard shadows)
 * uses `weight` (1).  Push constants and sample_data: passes/shadow_volume/interface.py.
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

float sample_weight(vec3 x, vec3 n)
{
  float total = 0.0;
  for (int j = 0; j < sample_data.count; j++) {
    total += geometric_term(x, n, sample_data.points[j]);
  }
  /* a pixel no point reaches (all behind its horizon): the plain share, as the shading gives it 0 */
  return total > 0.0 ? geometric_term(x, n, sample_data.points[sample_index]) / total : weight;
}

void main()
{
  ivec2 px = ivec2(gl_FragCoord.xy);
  float count = texelFetch(counts, px, 0).r;
  vec4 p = texelFetch(g_position, px, 0);
  bool surface = p.w != 0.0;
  float w = weight;
  if (sample_index >= 0 && surface) {
    w = sample_weight(p.xyz, normalize(texelFetch(g_normal, px, 0).xyz));
  }
  out_visibility = vec4(w * ((surface && abs(count) > COUNT_EPS) ? 0.0 : 1.0), 0.0, 0.0, 1.0);
}
