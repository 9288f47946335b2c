/* Instanced draws: instance i's matrices from the matrix texture `instance_mats` (RGBA32F).
 *
 * Instance i lies in row i / INSTANCES_PER_ROW, texels TEXELS_PER_INSTANCE * (i % INSTANCES_PER_ROW)
 * on: the model matrix's four columns, then the normal matrix's three (see core/instances.py,
 * matrix_texels).  The draw's texture holds only the instances it draws (culled on the CPU).
 */
ivec2 instance_texel(int i)
{
  return ivec2(TEXELS_PER_INSTANCE * (i % INSTANCES_PER_ROW), i / INSTANCES_PER_ROW);
}

mat4 instance_model(int i)
{
  ivec2 t = instance_texel(i);
  return mat4(texelFetch(instance_mats, t, 0),
              texelFetch(instance_mats, t + ivec2(1, 0), 0),
              texelFetch(instance_mats, t + ivec2(2, 0), 0),
              texelFetch(instance_mats, t + ivec2(3, 0), 0));
}

mat3 instance_normal(int i)
{
  ivec2 t = instance_texel(i) + ivec2(4, 0);
  return mat3(texelFetch(instance_mats, t, 0).xyz,
              texelFetch(instance_mats, t + ivec2(1, 0), 0).xyz,
              texelFetch(instance_mats, t + ivec2(2, 0), 0).xyz);
}
