/* Shadow-map depth pass, fragment stage.
 *
 * Stores the caster's distance along the light slot's axis, normalised to [0, 1] over the
 * slot's [near, far] range: depth_near = near, depth_inv_range = 1 / (far - near).  The
 * visibility pass compares receivers against this same linear measure.  The depth test
 * (LESS) keeps the nearest caster per texel; cleared texels stay 1.0 = "no caster".
 * The colour output is 1: the depth pass writes no colour, the hole check (caps drawn against a
 * finished map, ShadowMap._caps_show) counts the texels where a cap is nearer than the map.
 */
void main()
{
  gl_FragDepth = clamp((lin_depth - depth_near) * depth_inv_range, 0.0, 1.0);
  out_unused = vec4(1.0);
}
