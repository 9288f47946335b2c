/* SSAO shared helpers: G-buffer access in view space.
 *
 * The G-buffer stores world positions and world normals; SSAO works in view space
 * (camera at the origin looking down -Z) because depth comparisons and the screen
 * projection are simplest there.  The view matrix is rigid, so world-unit radii and
 * biases are view-unit radii and biases too.
 *
 * Every AO pass runs at the AO resolution (full, or half with `ao_scale == 2`); the
 * G-buffer texel that stands for AO pixel `p` is `p * ao_scale` (the lower-left texel
 * of its 2x2 block), so all passes agree on which surface point an AO pixel describes.
 *
 * Positions come from the G-buffer's hardware depth (one float per texel, and the only
 * G-buffer value a sample needs) rather than its world-position target: view z is a
 * rational function of window depth for any perspective or orthographic projection
 * (lens shift included), and on a plane window depth is affine in screen space, so
 * interpolating it gives points exactly on the plane.
 *
 * The AO pass also writes a packed AO-resolution texture, `vec4(ao, distance, oct
 * normal)`: distance = -view z (0 marks the background), the view-space normal
 * octahedron-encoded.  The blur and upsampling passes read everything a tap needs from
 * that one texel instead of three G-buffer fetches and two matrix products.
 * Settings are named push constants, declared with their meaning per shader in
 * PUSH_CONSTANTS of passes/ssao.py (ao_scale in every pass).
 */
#define PI 3.14159265358979
#define HALF_PI 1.57079632679490
#define MIN_VIEW_DEPTH 1e-6 /* guards divisions by the view depth of points on the near plane */

/* The G-buffer texel an AO pixel reads (its 2x2 block's lower-left texel at half resolution). */
ivec2 gbuffer_texel(ivec2 ao_px, int scale)
{
  return min(ao_px * scale, ivec2(view_data.size.xy) - 1);
}

/* World -> view space, for a point and for a direction. */
vec3 to_view_point(vec3 world)
{
  return (view_data.view * vec4(world, 1.0)).xyz;
}

vec3 to_view_dir(vec3 world)
{
  return mat3(view_data.view) * world;
}

/* Unit vector, or `fallback` when `v` is (almost) zero: never NaN. */
vec3 safe_normalize(vec3 v, vec3 fallback)
{
  float len2 = dot(v, v);
  return (len2 > 1e-12) ? v * inversesqrt(len2) : fallback;
}

/* View-space z of the point with window depth `d` (the depth buffer's value, 0..1).  Holds for
 * any projection whose bottom two rows depend on z only (perspective and orthographic, with
 * lens shift): clip z = P22 z + P32, clip w = P23 z + P33 (GLSL P[column][row]). */
float view_z_from_depth(float d)
{
  mat4 P = view_data.proj;
  float zn = 2.0 * d - 1.0;
  return (P[3][2] - zn * P[3][3]) / (zn * P[2][3] - P[2][2]);
}

/* The view-space point with view z `z` seen at window position `frag` (full-resolution
 * pixels, pixel centres at +0.5); the projection has no skew (P10 = P01 = 0). */
vec3 view_point_from_z(vec2 frag, float z)
{
  mat4 P = view_data.proj;
  float w = P[2][3] * z + P[3][3];
  vec2 ndc = frag * view_data.size.zw * 2.0 - 1.0;
  vec2 inv_scale = 1.0 / vec2(P[0][0], P[1][1]); /* uniform: hoisted, one reciprocal per draw */
  return vec3((ndc * w - vec2(P[2][0], P[2][1]) * z - vec2(P[3][0], P[3][1])) * inv_scale, z);
}

vec3 view_point_from_depth(vec2 frag, float d)
{
  return view_point_from_z(frag, view_z_from_depth(d));
}

/* True for the depth of the background (the G-buffer clears depth to 1). */
bool is_background(float d)
{
  return d >= 1.0;
}

/* Octahedral encoding of a unit vector into [-1, 1]^2 and back (exact to float rounding). */
vec2 oct_encode(vec3 n)
{
  n /= max(abs(n.x) + abs(n.y) + abs(n.z), 1e-20);
  vec2 e = n.xy;
  if (n.z < 0.0) {
    e = (1.0 - abs(e.yx)) * vec2(e.x >= 0.0 ? 1.0 : -1.0, e.y >= 0.0 ? 1.0 : -1.0);
  }
  return e;
}

vec3 oct_decode(vec2 e)
{
  vec3 n = vec3(e, 1.0 - abs(e.x) - abs(e.y));
  float t = max(-n.z, 0.0);
  n.xy += vec2(n.x >= 0.0 ? -t : t, n.y >= 0.0 ? -t : t);
  return safe_normalize(n, vec3(0.0, 0.0, 1.0));
}

/* True for a perspective camera (camera_pos.w == 1), false for orthographic. */
bool is_perspective()
{
  return view_data.camera_pos.w > 0.5;
}

/* Full-resolution pixels per view-space unit at view depth 1 (perspective) or anywhere (orthographic). */
float pixels_per_unit_at_unit_depth()
{
  return 0.5 * view_data.size.y * view_data.proj[1][1];
}

/* Full-resolution pixels per view-space unit at view position `p` (vertical axis). */
float pixels_per_unit(vec3 p)
{
  float scale = pixels_per_unit_at_unit_depth();
  return is_perspective() ? scale / max(-p.z, MIN_VIEW_DEPTH) : scale;
}

/* Unit vector from `p` towards the camera. */
vec3 view_vector(vec3 p)
{
  return is_perspective() ? safe_normalize(-p, vec3(0.0, 0.0, 1.0)) : vec3(0.0, 0.0, 1.0);
}

/* True when integer texel `px` lies inside the full-resolution G-buffer. */
bool inside_gbuffer(ivec2 px)
{
  return all(greaterThanEqual(px, ivec2(0))) && all(lessThan(px, ivec2(view_data.size.xy)));
}

/* Edge-stopping weight of a neighbour at point `q` with normal `n_q`, seen from the centre
 * (point `c`, normal `n_c`; all in one space): a Gaussian in the distance from the centre's
 * tangent plane (scale `sigma`) times the normals' agreement raised to EDGE_NORMAL_POWER.
 * Shared by the bilateral blur and the upsampler so neither bleeds AO across silhouettes or
 * creases. */
#define EDGE_NORMAL_POWER 8 /* the normal term's exponent: three squarings, not pow() */
float edge_weight(vec3 c, vec3 n_c, vec3 q, vec3 n_q, float sigma)
{
  float d = dot(n_c, q - c) / sigma;
  float a = max(dot(n_c, n_q), 0.0);
  a *= a;
  a *= a;
  return exp(-d * d) * (a * a);
}

/* What the AO pass writes to the packed target for a background pixel: open, distance 0. */
#define PACKED_BACKGROUND vec4(1.0, 0.0, 0.0, 0.0)

vec4 pack_ao(float ao, vec3 p_view, vec3 n_view)
{
  return vec4(ao, max(-p_view.z, MIN_VIEW_DEPTH), oct_encode(n_view));
}
