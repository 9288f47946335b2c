/* Shadow volumes, vertex stage: two instanced draws emit every volume face of one mesh.
 *
 * Two draws per mesh share this stage: edge records with an indexed 4-vertex quad template
 * (`corner` 0..3, triangles 0-1-2 and 0-2-3: four vertex invocations per quad) and caster
 * triangles with a 6-vertex template (`corner` 0..5).  Instance `gl_InstanceID +
 * instance_offset` below vol.edge_records is an edge record, the rest are triangles:
 *   edge record: the quad (v, u, u_inf, v_inf), outward for a light-facing face walking
 *                u -> v, weighted by the edge multiplicity m = sum d(t) s(t) of its faces;
 *   triangle:    near cap (a, b, c) and far cap (a_inf, c_inf, b_inf), weighted by s(t).
 * A weight of 0 (non-silhouette edge, face edge-on to the light) collapses all vertices of
 * the primitive to one point outside the clip volume: nothing is rasterised.
 * "_inf" points are extruded away from the light to infinity (w = 0); with the infinite
 * far plane of vol.mvp they are never clipped.  Everything is in the mesh's raw space:
 * the light comes in transformed by the inverse model matrix.
 */

/* s(t) of this light, written by the face-sign pass (sign_vert.glsl) before the volumes are
 * drawn: every edge and cap reads the one value per face, so a triangle's volume is closed
 * even where the sign of a nearly edge-on face is decided by rounding. */
float face_sign(int face)
{
  return fetch(signs, face).r;
}

const vec4 CULLED = vec4(0.0, 0.0, -2.0, 1.0); /* outside the near plane: clipped */

void main()
{
  int k = int(corner + 0.5);
  int inst = gl_InstanceID + instance_offset;
  float w = 0.0;
  int vid;
  bool at_inf;
  if (inst < vol.edge_records) {
    vec4 rec = fetch(records, inst);
    for (int slot = 0; slot < 2; slot++) {
      float code = (slot == 0) ? rec.z : rec.w;
      if (code != 0.0) {
        w += sign(code) * face_sign(int(abs(code)) - 1);
      }
    }
    vid = int((k == 1 || k == 2) ? rec.x : rec.y);
    at_inf = (k >= 2);
  }
  else {
    vec4 tri = fetch(triangles, inst - vol.edge_records);
    w = face_sign(int(tri.w));
    /* near cap a, b, c; far cap a, c, b (reversed: it faces away from the light) */
    vid = int((k == 0 || k == 3) ? tri.x : ((k == 1 || k == 5) ? tri.y : tri.z));
    at_inf = (k >= 3);
  }
  weight = w;
  if (w == 0.0) {
    gl_Position = CULLED;
    depth_h = vec2(0.0, 1.0);
    return;
  }
  vec3 p = fetch(vertices, vid).xyz;
  vec4 ph = vec4(p, 1.0);
  if (at_inf) {
    vec3 away = p * vol.light.w - vol.light.xyz;
    float len2 = dot(away, away);
    /* only a face holding the light (weight 0 above) can have a vertex at the light */
    ph = vec4((len2 > 0.0) ? away * inversesqrt(len2) : vec3(0.0, 0.0, -1.0), 0.0);
  }
  depth_h = vec2(dot(vol.depth_obj, ph), ph.w);
  gl_Position = vol.mvp * ph;
}
