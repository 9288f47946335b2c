/* Shadow volumes, resolve: one light's z-fail count -> its visibility layer (1 = lit).
 *
 * A surface point is shadowed when any volume contains it, i.e. the count is non-zero.
 * Counts are sums of small integers in float32 (exact); COUNT_EPS (0.5, a define from
 * passes/shadow_volume/planning.py, whose debug picture tests counts the same way) absorbs nothing
 * but keeps the comparison away from 0.  Pixels without a surface are lit (unused).
 * `weight` (push constant, passes/shadow_volume/interface.py) is the share of the light one sample of its shape stands for: 1 for hard shadows;
 * 1/N when N samples are added up (additive blending) into soft shadows.
 */

void main()
{
  ivec2 px = ivec2(gl_FragCoord.xy);
  float count = texelFetch(counts, px, 0).r;
  bool surface = texelFetch(g_position, px, 0).w != 0.0;
  out_visibility = vec4(weight * ((surface && abs(count) > COUNT_EPS) ? 0.0 : 1.0), 0.0, 0.0, 1.0);
}
