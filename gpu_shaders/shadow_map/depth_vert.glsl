/* Shadow-map depth pass, vertex stage.
 *
 * Rasterises one shadow caster into one layer of the shadow-map array, as seen from one
 * light slot (a sun's orthographic view, a spot's frustum or one cube face of a point
 * light).  `mvp` is light view-projection times the object's model matrix (composed on the
 * CPU so the push constants stay under 128 bytes).  `axis` gives the distance along the
 * slot's viewing axis directly from the raw mesh position (axis already carries the model
 * matrix): the fragment stage stores that *linear* distance, so depth precision is uniform
 * from the near to the far plane whatever the projection (a perspective depth would lose
 * most of its float precision far from the light, where the receivers are).
 *
 * INSTANCED (every instance of an instanced caster in one draw): instance gl_InstanceID's model
 * matrix comes from `instance_mats` (base/instance_lib.glsl); `mvp` and `axis` are then the
 * slot's own (world -> clip, world distance), applied to the instance's world position.
 */
void main()
{
#ifdef INSTANCED
  vec4 world = instance_model(gl_InstanceID) * vec4(pos, 1.0);
  lin_depth = dot(axis.xyz, world.xyz) + axis.w;
  gl_Position = mvp * world;
#else
  lin_depth = dot(axis.xyz, pos) + axis.w;
  gl_Position = mvp * vec4(pos, 1.0);
#endif
}
