/* G-buffer pass, vertex stage.
 *
 * Transforms one object's triangles (raw mesh coordinates) to the world with the object's
 * model matrix and to clip space with the frame's view-projection.  Normals use the
 * inverse-transpose so non-uniform scale keeps them perpendicular.  `local_pos` feeds the
 * checker pattern, which is defined in the object's own XY plane; `tex_uv` the material image.
 */
void main()
{
  vec4 world = model * vec4(pos, 1.0);
  world_pos = world.xyz;
  world_nor = transpose(inverse(mat3(model))) * nor;
  local_pos = pos;
  tex_uv = uv;
  vertex_color = vcol;
  gl_Position = view_data.view_proj * world;
}
