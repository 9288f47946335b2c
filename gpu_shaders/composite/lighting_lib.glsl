/* The lighting model, shared by the composite and the transparency pass: what one light gives a
 * diffuse surface point p with unit normal n, unshadowed (the caller multiplies its visibility):
 *
 *   light_irradiance(L, p, n) = L.color.rgb * max(N.L, 0) * falloff
 *
 * falloff is 1 for a sun, smoothstep(cos_outer, cos_inner, cos_angle) / d^2 for point and spot
 * lights (inverse-square; with Blender's Soft Falloff, Cycles' default for a light with a radius,
 * 1 / (d^2 + radius^2): the light seen as a disk of that radius facing the point).  An area light
 * is integrated exactly over its emitter (area_irradiance below).
 */

/* -- area lights ------------------------------------------------------------------------------
 * The irradiance a uniform Lambertian polygon of radiance Le gives a surface point x with normal n
 * is Le times the projected solid angle of the polygon above x's horizon (Lambert's polygon formula;
 * Arvo 1994 for the clipped polygon):
 *
 *   E = Le * 1/2 * |sum_i theta_i * dot(n, normalize(v_i x v_i+1))|
 *
 * with v_i the directions from x to the vertices and theta_i the angle between neighbours.  The
 * polygon is clipped to dot(n, v) >= 0 first (Sutherland-Hodgman, one edge at a time: a convex
 * polygon leaves the horizon once and comes back once, and the horizon edge closes it).  A disk or
 * ellipse is a polygon of AREA_DISK_SIDES vertices whose area matches (passes/composite.py).
 * Far away this is the point light's Le * A * cos_emit * cos_receive / d^2; close by it is exact,
 * where the point formula was off by up to 1.8x under a large light. */

/* theta * dot(n, normalize(a x b)) for the edge a -> b (not normalised), atan2 for small angles */
float edge_integral(vec3 a, vec3 b, vec3 n)
{
  a = normalize(a);
  b = normalize(b);
  vec3 g = cross(a, b);
  float s = length(g);
  float theta = atan(s, dot(a, b));
  return s > 1e-9 ? dot(n, g) * (theta / s) : 0.0;
}

vec3 area_vertex(LightData L, int k)
{
  if (L.axis_x.w == AREA_RECT) {
    vec2 c = vec2((k == 0 || k == 3) ? 1.0 : -1.0, (k < 2) ? 1.0 : -1.0);
    return L.position.xyz + c.x * L.axis_x.xyz + c.y * L.axis_y.xyz;
  }
  float phi = 6.28318530718 * float(k) / float(AREA_DISK_SIDES);
  return L.position.xyz + cos(phi) * L.axis_x.xyz + sin(phi) * L.axis_y.xyz;
}

/* projected solid angle of the light's emitter above x's horizon (0 behind the emitter) */
float area_irradiance(LightData L, vec3 x, vec3 n)
{
  if (dot(x - L.position.xyz, L.direction.xyz) <= 0.0) {
    return 0.0; /* one-sided: x is behind the emitter's plane */
  }
  int sides = (L.axis_x.w == AREA_RECT) ? 4 : AREA_DISK_SIDES;
  vec3 first = area_vertex(L, 0) - x;
  vec3 prev = first;
  float h_prev = dot(n, prev);
  vec3 exit_v = vec3(0.0), enter_v = vec3(0.0);
  bool exited = false, entered = false;
  float sum = 0.0;
  for (int k = 1; k <= sides; k++) {
    vec3 cur = (k == sides) ? first : area_vertex(L, k) - x;
    float h_cur = dot(n, cur);
    if (h_prev >= 0.0 && h_cur >= 0.0) {
      sum += edge_integral(prev, cur, n);
    }
    else if (h_prev >= 0.0 || h_cur >= 0.0) {
      vec3 c = prev + (cur - prev) * (h_prev / (h_prev - h_cur)); /* on the horizon */
      if (h_prev >= 0.0) {
        sum += edge_integral(prev, c, n);
        exit_v = c;
        exited = true;
      }
      else {
        sum += edge_integral(c, cur, n);
        enter_v = c;
        entered = true;
      }
    }
    prev = cur;
    h_prev = h_cur;
  }
  if (exited && entered) {
    sum += edge_integral(exit_v, enter_v, n); /* along the horizon back to where it came in */
  }
  return 0.5 * abs(sum);
}


vec3 light_irradiance(LightData L, vec3 p, vec3 n)
{
  if (L.position.w == LIGHT_AREA && L.axis_x.w != AREA_POINT) {
    return L.color.rgb * L.axis_y.w * area_irradiance(L, p, n);
  }
  vec3 to_light;
  float falloff = 1.0;
  if (L.position.w == LIGHT_SUN) {
    to_light = -L.direction.xyz;
  }
  else {
    vec3 d = L.position.xyz - p;
    float dist2 = max(dot(d, d), 1e-8);
    to_light = d * inversesqrt(dist2);
    falloff = 1.0 / (dist2 + L.soft_radius2);
    if (L.position.w == LIGHT_SPOT) {
      falloff *= smoothstep(L.direction.w, L.color.w, dot(-to_light, L.direction.xyz));
    }
    else if (L.position.w == LIGHT_AREA) {
      falloff *= max(dot(-to_light, L.direction.xyz), 0.0);
    }
  }
  float ndotl = max(dot(n, to_light), 0.0);
  return L.color.rgb * ndotl * falloff;
}
