/* Instanced draws: instance i's matrices from the matrix texture `instance_mats` (RGBA32F).
 *
 * Instance i lies in row i / INSTANCES_PER_ROW, texels TEXELS_PER_INSTANCE * (i % INSTANCES_PER_ROW)
 * on: the first three rows of its (affine) model matrix (see core/instances.py, matrix_texels).  The
 * draw's texture holds only the instances it draws (culled on the CPU).  Three fetches, and the normal
 * matrix worked out here rather than fetched: on llvmpipe a texel fetch per vertex costs more than the
 * arithmetic that replaces it.
 */
ivec2 instance_texel(int i)
{
  return ivec2(TEXELS_PER_INSTANCE * (i % INSTANCES_PER_ROW), i / INSTANCES_PER_ROW);
}

mat4 instance_model(int i)
{
  ivec2 t = instance_texel(i);
  return transpose(mat4(texelFetch(instance_mats, t, 0),
                        texelFetch(instance_mats, t + ivec2(1, 0), 0),
                        texelFetch(instance_mats, t + ivec2(2, 0), 0),
                        vec4(0.0, 0.0, 0.0, 1.0)));
}

/* A matrix along the inverse-transpose of `model`'s 3x3: its cofactor matrix times the determinant's sign
 * (the fragment stage normalises the normal, so only the direction counts; zero for a singular matrix).
 * The columns are first scaled by a power of two near 1 / the first one's length (exact), so the cross
 * products stay in float32's range for an instance scaled by 1e-20 or 1e20. */
mat3 instance_normal(mat4 model)
{
  mat3 a = mat3(model);
  float len0 = length(a[0]);
  a *= (len0 > 0.0 && len0 < 3.0e38) ? exp2(-floor(log2(len0))) : 1.0;
  vec3 c0 = cross(a[1], a[2]);
  return mat3(c0, cross(a[2], a[0]), cross(a[0], a[1])) * sign(dot(a[0], c0));
}
