/* Shadow volumes, fragment stage: z-fail counting without a stencil buffer.
 *
 * Each volume face adds its weight into an R32F target under additive blending, negated
 * when the camera sees its outside (gl_FrontFacing): entering a volume counts -1, leaving
 * +1.  Mode 0 (counting, vol.debug_fog == 0) keeps only faces *behind* the pixel's
 * G-buffer surface, so the sum is the number of volumes containing the surface point
 * (z-fail: right with the camera inside a volume or the near plane cutting one).
 * "Behind" is decided here against the G-buffer world position, not the depth buffer,
 * because the volume pass uses an infinite far plane: depth_h = (view depth, w)
 * interpolated, compared as depth_h.x > (surface depth - bias) * depth_h.y so points at
 * infinity (w = 0) are behind.  The bias (vol.depth_bias) moves the test point towards
 * the camera so the surface's own near cap counts.
 * Mode 1 (debug, vol.debug_fog == 1) counts |weight| of faces in front of the surface:
 * the volumes as fog.
 */
void main()
{
  vec4 p = texelFetch(g_position, ivec2(gl_FragCoord.xy), 0);
  bool surface = p.w != 0.0;
  float surface_depth = dot(vol.depth_world, vec4(p.xyz, 1.0));
  bool behind = surface && depth_h.x > (surface_depth - vol.depth_bias) * depth_h.y;
  if (vol.debug_fog == 0) {
    if (!behind) {
      discard;
    }
    out_count = vec4(gl_FrontFacing ? -weight : weight, 0.0, 0.0, 1.0);
  }
  else {
    if (behind) {
      discard;
    }
    out_count = vec4(abs(weight), 0.0, 0.0, 1.0);
  }
}
