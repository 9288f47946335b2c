/* Shadow volumes, shared by the vertex stage: data-texture fetches and the face sign.
 *
 * Mesh data lives in float32 RGBA textures DATA_WIDTH texels wide (row-major by index):
 * vertices (xyz), face planes (n.xyz, d), caster triangles (a, b, c, face) and edge records
 * (u, v, f0, f1) where f = +/-(face + 1) carries the face's walking direction along the edge
 * and 0 marks an empty slot.  Indices are exact float integers (< 2^24).
 */
#define DATA_WIDTH (1 << DATA_SHIFT)

vec4 fetch(sampler2D tex, int i)
{
  return texelFetch(tex, ivec2(i & (DATA_WIDTH - 1), i >> DATA_SHIFT), 0);
}

/* s(t): +1 if the face's winding normal points at the light, -1 if away, 0 when the light
 * lies within `params.x` of its plane (a volume without area: it is left out, which also
 * covers a light sitting exactly on a vertex).  In front-only mode (closed meshes with the
 * light outside) only light-facing faces cast.  One function for edges and caps, so both
 * see the same sign for the same face and every triangle's volume stays closed. */
float face_sign(int face)
{
  vec4 plane = fetch(planes, face);
  float side = (dot(plane.xyz, vol.light.xyz) - plane.w * vol.light.w) * vol.params.y;
  float s = (abs(side) <= vol.params.x) ? 0.0 : sign(side);
  return (vol.counts.y != 0) ? max(s, 0.0) : s;
}
