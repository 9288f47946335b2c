/* Shadow volumes, face-sign pass: s(t) of every face for one light, one point per face.
 *
 * Vertex f (gl_VertexID; a plain draw, no instancing) writes texel (f % DATA_WIDTH, f / DATA_WIDTH) of an R16F target as wide as the
 * data textures.  s = +1 if the face's winding normal points at the light, -1 if away, 0 when
 * the light lies within vol.plane_tolerance of its plane (a volume without interior: left out,
 * which also covers a light exactly at a vertex: every face around it holds the light).
 * vol.orientation flips the winding for mirrored objects.  In front-only mode (closed meshes,
 * light outside) only light-facing faces cast.  Faces that do not cast have a zero plane.
 */
void main()
{
  int f = gl_VertexID;
  vec4 plane = fetch(planes, f);
  float side = (dot(plane.xyz, vol.light.xyz) - plane.w * vol.light.w) * vol.orientation;
  float s = (abs(side) <= vol.plane_tolerance) ? 0.0 : sign(side);
  face_s = (vol.front_only != 0) ? max(s, 0.0) : s;
  vec2 texel = vec2(float(f & (DATA_WIDTH - 1)), float(f >> DATA_SHIFT)) + 0.5;
  /* `corner` is 0 for every point: read so the attribute stays bound */
  gl_Position = vec4(texel / vec2(textureSize(planes, 0)) * 2.0 - 1.0 + corner, 0.0, 1.0);
}
