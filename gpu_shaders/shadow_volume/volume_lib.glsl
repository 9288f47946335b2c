/* Shadow volumes, shared by the vertex stages: data-texture fetches.
 *
 * Mesh data lives in float32 RGBA textures DATA_WIDTH texels wide (row-major by index):
 * vertices (xyz), face planes (n.xyz, d), caster triangles (a, b, c, face) and edge records
 * (u, v, f0, f1) where f = +/-(face + 1) carries the face's walking direction along the edge
 * and 0 marks an empty slot; face signs (R16F) per light.  Indices are exact float integers
 * (< 2^24).  DATA_WIDTH = 1 << DATA_SHIFT and DATA_SHIFT are defines from
 * passes/shadow_volume/interface.py, as is the VolumeBlock struct (`vol`).
 */

vec4 fetch(sampler2D tex, int i)
{
  return texelFetch(tex, ivec2(i & (DATA_WIDTH - 1), i >> DATA_SHIFT), 0);
}
