/* Shadow volumes, fragment stage: counting without a stencil buffer.
 *
 * Each volume face adds its weight into an R32F target under additive blending (soft shadows: one
 * channel of an RGBA32F target, four light samples at once; the colour mask picks it, so the weight
 * goes to every channel here).  "Behind"
 * is decided here against the G-buffer world position, not the depth buffer, because the
 * volume pass uses an infinite far plane: depth_h = (view depth, w) interpolated, compared
 * as depth_h.x > (surface depth - bias) * depth_h.y so points at infinity (w = 0) are
 * behind.  The bias (vol.depth_bias) moves the test point towards the camera.
 * vol.count_mode (defines from passes/shadow_volume/interface.py, which declares VolumeBlock):
 *   COUNT_ZFAIL: faces *behind* the biased test point, -weight where the camera sees a face's
 *     outside (gl_FrontFacing: entering), +weight otherwise: the sum is the number of volumes
 *     containing the test point, right with the camera inside a volume or the near plane
 *     cutting one (the surface's own near cap lies behind the test point: it counts);
 *   COUNT_ZPASS: faces *in front of* the test point with the opposite signs: the same number,
 *     valid only when no volume reaches the near-plane rectangle (the CPU proves it);
 *   COUNT_FOG (debug): |weight| of faces in front of the surface: the volumes as fog.
 */
void main()
{
  vec4 p = texelFetch(g_position, ivec2(gl_FragCoord.xy), 0);
  bool surface = p.w != 0.0;
  float surface_depth = dot(vol.depth_world, vec4(p.xyz, 1.0));
  bool behind = surface && depth_h.x > (surface_depth - vol.depth_bias) * depth_h.y;
  if (vol.count_mode == COUNT_ZFAIL) {
    if (!behind) {
      discard;
    }
    out_count = vec4(gl_FrontFacing ? -weight : weight);
  }
  else if (vol.count_mode == COUNT_ZPASS) {
    if (!surface || behind) {
      discard;
    }
    out_count = vec4(gl_FrontFacing ? weight : -weight);
  }
  else {
    if (behind) {
      discard;
    }
    out_count = vec4(abs(weight));
  }
}
