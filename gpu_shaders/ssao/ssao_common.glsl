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

/* True for a perspective camera (camera_pos.w == 1), false for orthographic. */
bool is_perspective()
{
  return view_data.camera_pos.w > 0.5;
}

/* Full-resolution pixels per view-space unit at view position `p` (vertical axis). */
float pixels_per_unit(vec3 p)
{
  float scale = 0.5 * view_data.size.y * view_data.proj[1][1];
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

/* Edge-stopping weight of a neighbour at world point `q` with normal `n_q`, seen from the centre
 * (world point `c`, normal `n_c`): a Gaussian in the distance from the centre's tangent plane
 * (scale `sigma`) times the normals' agreement raised to `normal_power`.  Shared by the bilateral
 * blur and the upsampler so neither bleeds AO across silhouettes or creases. */
float edge_weight(vec3 c, vec3 n_c, vec3 q, vec3 n_q, float sigma, float normal_power)
{
  float d = dot(n_c, q - c) / sigma;
  return exp(-d * d) * pow(max(dot(n_c, n_q), 0.0), normal_power);
}
