/* G-buffer pass, vertex stage.
 *
 * Transforms one object's triangles (raw mesh coordinates) to the world with the object's
 * model matrix and to clip space with the frame's view-projection.  Normals use the
 * inverse-transpose so non-uniform scale keeps them perpendicular; the matrix is first scaled
 * by a power of two near 1 / its first column's length (exact: the result is the same bits)
 * so the inverse's determinant stays in float32's range for a mesh scaled by 1e-12 or 1e12
 * (where it over- or underflowed into NaN normals).  `local_pos` feeds the
 * checker pattern, which is defined in the object's own XY plane; `tex_uv` the material image.
 *
 * INSTANCED (an instanced object, one draw for all its instances): the model matrix of instance
 * gl_InstanceID comes from `instance_mats`, its normal matrix from that (instance_lib.glsl); `model` is
 * then the identity.
 */
void main()
{
#ifdef INSTANCED
  mat4 inst = instance_model(gl_InstanceID);
  vec4 world = model * (inst * vec4(pos, 1.0));
  world_nor = mat3(model) * (instance_normal(inst) * nor);
#else
  vec4 world = model * vec4(pos, 1.0);
  mat3 m = mat3(model);
  float len0 = length(m[0]);
  float k = (len0 > 0.0 && len0 < 3.0e38) ? exp2(-floor(log2(len0))) : 1.0;
  world_nor = transpose(inverse(m * k)) * (nor * k);
#endif
  world_pos = world.xyz;
  local_pos = pos;
  tex_uv = uv;
  vertex_color = vcol;
  gl_Position = view_data.view_proj * world;
}
