/* Shadow volumes, silhouette method, vertex stage: the volume faces found on the CPU.
 *
 * The CPU (passes/shadow_volume/planning.py, numpy) finds one light's silhouette edges and, where the
 * light needs z-fail, its caps, as triangles indexing one static vertex buffer per mesh that
 * holds every vertex twice: pos = (p, 1) and (p, 0).  A vertex with pos.w == 0 is extruded here
 * away from the light to infinity (w = 0) with the same arithmetic as the all-edges path
 * (volume_vert.glsl), so both paths place every volume vertex identically.  Signs are in the
 * windings (a face of weight -m is drawn reversed with weight m); the magnitude comes per draw
 * as group_weight.  Everything is in the mesh's raw space: the light comes in transformed by
 * the inverse model matrix, the clip planes by the model matrix.
 */
void main()
{
  weight = group_weight;
  vec4 ph = vec4(pos.xyz, 1.0);
  if (pos.w == 0.0) {
    vec3 away = pos.xyz * vol.light.w - vol.light.xyz;
    float len2 = dot(away, away);
    /* only a face holding the light (never drawn) can have a vertex at the light */
    ph = vec4((len2 > 0.0) ? away * inversesqrt(len2) : vec3(0.0, 0.0, -1.0), 0.0);
  }
  depth_h = vec2(dot(vol.depth_obj, ph), ph.w);
  gl_Position = vol.mvp * ph;
#ifdef USE_CLIP_DISTANCES
  /* constant indices: GLSL leaves gl_ClipDistance unsized here.
   * z-pass only (enabled by gpu.state.clip_distances_set): the box of every receiver and the
   * near-plane rectangle; nothing outside it can lie between the camera and a surface */
  gl_ClipDistance[0] = dot(vol.clip_planes[0], ph);
  gl_ClipDistance[1] = dot(vol.clip_planes[1], ph);
  gl_ClipDistance[2] = dot(vol.clip_planes[2], ph);
  gl_ClipDistance[3] = dot(vol.clip_planes[3], ph);
  gl_ClipDistance[4] = dot(vol.clip_planes[4], ph);
  gl_ClipDistance[5] = dot(vol.clip_planes[5], ph); /* CLIP_PLANES (the VolumeBlock's define) is 6 */
#endif
}
