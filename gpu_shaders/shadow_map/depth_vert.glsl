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
 */
void main()
{
  lin_depth = dot(axis.xyz, pos) + axis.w;
  gl_Position = mvp * vec4(pos, 1.0);
}
