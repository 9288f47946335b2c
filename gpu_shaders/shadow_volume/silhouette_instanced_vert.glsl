/* Shadow volumes, silhouette method, instanced objects: the volume faces of every instance in one draw.
 *
 * The CPU (passes/shadow_volume/instanced.py, numpy) plans all instances of one mesh at once; each volume
 * vertex arrives as one int code = instance * 4V + 2 * vertex + (weight - 1), vertex < V in place,
 * vertex >= V extruded to infinity.  The mesh's vertices come from a data texture, the instance's mvp,
 * depth row, light (mesh coordinates) and clip planes from instance_data (INSTANCE_TEXELS texels per
 * instance).  From there the arithmetic is silhouette_vert.glsl's, so an instance's volume is placed as
 * the per-object path places it.
 */
void main()
{
  int per = 4 * n_vertices;
  int inst = code / per;
  int rest = code - inst * per;
  int vi = rest >> 1;
  weight = float((rest & 1) + 1);
  bool extruded = vi >= n_vertices;
  int v = extruded ? vi - n_vertices : vi;
  vec3 p = texelFetch(vertices, ivec2(v & (DATA_WIDTH - 1), v >> DATA_SHIFT), 0).xyz;
  int base = inst * INSTANCE_TEXELS;
  ivec2 at = ivec2(base & (DATA_WIDTH - 1), base >> DATA_SHIFT);
  mat4 mvp = mat4(texelFetch(instance_data, at, 0),
                  texelFetch(instance_data, at + ivec2(1, 0), 0),
                  texelFetch(instance_data, at + ivec2(2, 0), 0),
                  texelFetch(instance_data, at + ivec2(3, 0), 0));
  vec4 depth_obj = texelFetch(instance_data, at + ivec2(4, 0), 0);
  vec4 light = texelFetch(instance_data, at + ivec2(5, 0), 0);
  vec4 ph = vec4(p, 1.0);
  if (extruded) {
    vec3 away = p * light.w - light.xyz;
    float len2 = dot(away, away);
    ph = vec4((len2 > 0.0) ? away * inversesqrt(len2) : vec3(0.0, 0.0, -1.0), 0.0);
  }
  depth_h = vec2(dot(depth_obj, ph), ph.w);
  gl_Position = mvp * ph;
#ifdef USE_CLIP_DISTANCES
  gl_ClipDistance[0] = dot(texelFetch(instance_data, at + ivec2(6, 0), 0), ph);
  gl_ClipDistance[1] = dot(texelFetch(instance_data, at + ivec2(7, 0), 0), ph);
  gl_ClipDistance[2] = dot(texelFetch(instance_data, at + ivec2(8, 0), 0), ph);
  gl_ClipDistance[3] = dot(texelFetch(instance_data, at + ivec2(9, 0), 0), ph);
  gl_ClipDistance[4] = dot(texelFetch(instance_data, at + ivec2(10, 0), 0), ph);
  gl_ClipDistance[5] = dot(texelFetch(instance_data, at + ivec2(11, 0), 0), ph);
#endif
}
