/* Shadow-map visibility: what both visibility passes share (visibility_frag.glsl, one draw per
 * light, and visibility_fused_frag.glsl, every light in one draw).
 *
 * For every G-buffer pixel (world position p, shading normal n) it finds the light's slot
 * (the sun's or spot's single map, or the cube face of a point light that p lies in),
 * projects p into it and compares depths with one of four filters:
 *   FILTER_HARD     one tap, the nearest texel;
 *   FILTER_PCF      N x N bilinear percentage-closer filter (the original's 5 x 5 box, smoothed);
 *   FILTER_POISSON  16 bilinear taps on a Poisson disc of diameter N texels, rotated per pixel;
 *   FILTER_PCSS     percentage-closer soft shadows: a blocker search, a penumbra estimate from
 *                   the light radius, then a Poisson filter of that size.
 * Bias (all sizes in texels of the map at the receiver, so one set of defaults fits any
 * scene scale, map size and light distance):
 *   normal offset   the lookup point moves off the surface along n by `normal_offset` texels;
 *   receiver plane  each tap's reference depth is the receiver's *tangent plane* evaluated
 *                   at that tap's texel centre (exact for flat receivers: no acne from the
 *                   kernel's width or from texel quantisation, and no over-biasing either);
 *   constant/slope  what remains (curvature, shading-normal tilt, rounding) is covered by
 *                   `bias_constant + bias_slope * tan(theta)` texels along the light axis.
 * Stored depth is linear in distance along the slot axis (see depth_frag.glsl); the
 * tangent plane is affine in texel coordinates in that distance for orthographic slots and
 * in its reciprocal for perspective ones, which is why `h` below switches between the two.
 * Texels outside a slot's window and empty slots hold no caster: lit.
 *
 * Settings (push constants, declared with their meaning in VISIBILITY_PUSH_CONSTANTS of
 * passes/shadow_map/iface.py, from the settings' rows in passes/shadow_map/settings.py):
 * light_index (light_first for the fused pass), kernel, map_size, bias_constant, bias_slope,
 * normal_offset.  The uniform blocks (ShadowBlock: SlotData, LightSlots; SlotFrameBlock) are
 * generated from their declarations in iface.py.
 * Defines from Python (visibility_defines), so both sides share one value:
 *   FILTER            the filter of this variant, one of FILTER_HARD, FILTER_PCF,
 *                     FILTER_POISSON, FILTER_PCSS (the filter setting's define="FILTER");
 *   LAYOUT_SINGLE/_CUBE/_CASCADE/_SAMPLES  how a light's LightSlots are laid out (LAYOUT_CODE;
 *                     the per-light path reads a sampled light's first map only);
 *   PCSS_MAX_RADIUS   most texels a PCSS blocker search or penumbra filter may reach (the
 *                     map margin, margin_texels(), covers it).
 */

/* steepest receiver slope (tan of the angle between normal and light) the plane bias follows */
#define MAX_TAN 20.0
#define POISSON_TAPS 16
/* how far (texels) the filter reaches from the lookup point */
#if FILTER == FILTER_PCSS
#define FILTER_REACH PCSS_MAX_RADIUS
#elif FILTER == FILTER_HARD
#define FILTER_REACH 1.0
#else
#define FILTER_REACH (0.5 * float(kernel) + 1.0)
#endif

const vec2 POISSON[POISSON_TAPS] = vec2[](
  vec2(0.4088, -0.7801), vec2(-0.2442, 0.1907), vec2(-0.5219, 0.8805), vec2(0.2785, 0.2222),
  vec2(0.6061, 0.5075), vec2(-0.4990, -0.2338), vec2(0.4176, -0.1579), vec2(0.0432, 0.6195),
  vec2(0.7940, -0.3535), vec2(0.0570, -0.3916), vec2(0.8961, 0.0985), vec2(-0.9522, 0.3033),
  vec2(-0.5662, -0.7359), vec2(-0.9623, -0.2086), vec2(0.3640, 0.8864), vec2(-0.1197, -0.8471));

/* One receiver as seen from one slot: everything a tap needs. */
struct Receiver {
  vec2 c;        /* texel coordinates of the lookup point (texel centres at integers) */
  float h;       /* distance along the axis (orthographic) or its reciprocal (perspective) */
  vec2 grad;     /* d h / d texel on the receiver's tangent plane */
  float bias;    /* depth bias, in normalised stored-depth units */
  float z;       /* distance along the axis of the lookup point */
  float texel;   /* world size of one texel at the receiver */
  int layer;
  bool persp;
  float near;
  float inv_range;
};

/* The end of a receiver's set-up, the same in both visibility paths: the lookup point a0 (texel
 * coordinates, h), the tangent plane's gradient of h per texel, clamped for a receiver the light sees
 * edge-on (the plane is followed only up to MAX_TAN), and the constant + slope-scaled bias. */
void set_receiver_plane(inout Receiver R, vec3 a0, vec2 grad, float tan_t)
{
  float gmax = MAX_TAN * R.texel * (R.persp ? a0.z * a0.z : 1.0);
  float glen = length(grad);
  R.c = a0.xy;
  R.h = a0.z;
  R.grad = grad * ((glen > gmax) ? gmax / glen : 1.0);
  R.bias = R.texel * (bias_constant + bias_slope * tan_t) * R.inv_range;
}

/* A sun's cascades (passes/shadow_map/cascades.py): the cascade (0..3) whose view-depth range holds
 * p; cascade_end is 1e30 from the last one on, so the last one takes every depth past its start. */
int cascade_index(LightSlots ls, vec3 p)
{
  float d = dot(ls.eye_axis.xyz, p) + ls.eye_axis.w;
  int k = 0;
  for (int i = 0; i < 3; i++) {
    if (d > ls.cascade_end[i]) {
      k = i + 1;
    }
  }
  return k;
}

/* The weight of the next cascade at p (0 outside a blend band, or for a light without cascades)
 * and its slot: over the last cascade_blend share of a cascade's range (from the previous one's
 * end, 0 for the first) the two maps' visibilities are mixed linearly in view depth, so no seam
 * shows where the texel size changes (cascades.py fits the next cascade from there). */
float cascade_blend(int light, vec3 p, out int next)
{
  LightSlots ls = shadow_data.lights[light];
  next = -1;
  float w = 0.0;
  if (ls.slot_layout == LAYOUT_CASCADE) {
    int k = cascade_index(ls, p);
    float band = ls.cascade_blend * (ls.cascade_end[k] - ((k > 0) ? ls.cascade_end[k - 1] : 0.0));
    if (k < 3 && ls.cascade_end[k] < 1e29 && band > 0.0) {
      float d = dot(ls.eye_axis.xyz, p) + ls.eye_axis.w;
      next = ls.faces_xy[k + 1];
      w = clamp((d - (ls.cascade_end[k] - band)) / band, 0.0, 1.0);
    }
  }
  return (next >= 0) ? w : 0.0;
}

int slot_of_light(int light, vec3 p, vec3 light_pos)
{
  LightSlots ls = shadow_data.lights[light];
  ivec4 a = ls.faces_xy;
  ivec2 b = ls.faces_z;
  if (ls.slot_layout == LAYOUT_SINGLE) {
    return a.x;
  }
  vec3 d = p - light_pos;
  vec3 m = abs(d);
  if (ls.slot_layout == LAYOUT_SAMPLES) {
    /* the per-light path: the first point's cube face of p (faces chosen from the light's centre);
     * faces_xy.x is that point's first slot * 64 + the mask of its faces with a slot */
    int face = (m.x >= m.y && m.x >= m.z) ? ((d.x >= 0.0) ? 0 : 1) :
                                             ((m.y >= m.z) ? ((d.y >= 0.0) ? 2 : 3) : ((d.z >= 0.0) ? 4 : 5));
    int mask = a.x % 64;
    return (((mask >> face) & 1) != 0) ? a.x / 64 + bitCount(mask & ((1 << face) - 1)) : -1;
  }
  if (ls.slot_layout == LAYOUT_CASCADE) {
    return a[cascade_index(ls, p)];
  }
  /* cube: faces in the order +X, -X, +Y, -Y, +Z, -Z; the major axis of p - light picks one */
  if (m.x >= m.y && m.x >= m.z) {
    return (d.x >= 0.0) ? a.x : a.y;
  }
  if (m.y >= m.z) {
    return (d.y >= 0.0) ? a.z : a.w;
  }
  return (d.z >= 0.0) ? b.x : b.y;
}

/* texel coordinates and h of a world point in a slot */
vec3 project_slot(SlotData S, vec3 x, float size, bool persp)
{
  vec4 clip = S.view_proj * vec4(x, 1.0);
  vec2 uv = clip.xy / clip.w * 0.5 + 0.5;
  float z = dot(S.axis.xyz, x) + S.axis.w;
  float h = persp ? 1.0 / max(z, 1e-12) : z;
  return vec3(uv * size - 0.5, h);
}

float h_to_depth(Receiver R, float h)
{
  float z = R.persp ? 1.0 / h : h;
  return (z - R.near) * R.inv_range;
}

/* 1 = lit, 0 = shadowed, for one texel against the receiver plane; `stored`: the texel's depth (1 off the map) */
float tap_depth(Receiver R, ivec2 texel, int size, out float stored)
{
  if (any(lessThan(texel, ivec2(0))) || any(greaterThanEqual(texel, ivec2(size)))) {
    stored = 1.0;
    return 1.0;
  }
  stored = texelFetch(shadow_depth, ivec3(texel, R.layer), 0).r;
  vec2 delta = vec2(texel) - R.c;
  float h = R.h + dot(R.grad, delta);
  if (R.persp) {
    h = max(h, 0.1 * R.h);
  }
  float ref = min(h_to_depth(R, h) - R.bias, 1.0);
  return (stored < ref) ? 0.0 : 1.0;
}

/* 1 = lit, 0 = shadowed, for one texel against the receiver plane */
float tap(Receiver R, ivec2 texel, int size)
{
  float stored;
  return tap_depth(R, texel, size, stored);
}

/* lit (1) or shadowed (0), per texel, for the 2 x 2 block whose lower-left texel is b + (i, j):
 * textureGather's order is (i, j+1), (i+1, j+1), (i+1, j), (i, j).  The test is tap()'s,
 * stored < min((z - near) inv_range - bias, 1), with z the receiver plane's distance at the texel;
 * for a perspective slot (z = 1 / h) it is taken as h (near + (stored + bias) range) < 1 (with
 * stored < 1), the same inequality times h, which needs no division per texel. */
vec4 gather_lit(Receiver R, ivec2 b, int i, int j, float inv_size)
{
  vec2 t0 = vec2(b + ivec2(i, j));
  vec4 stored = textureGather(shadow_depth, vec3((t0 + 1.0) * inv_size, float(R.layer)));
  vec4 dx = vec4(t0.x, t0.x + 1.0, t0.x + 1.0, t0.x) - R.c.x;
  vec4 dy = vec4(t0.y + 1.0, t0.y + 1.0, t0.y, t0.y) - R.c.y;
  vec4 h = R.h + (R.grad.x * dx + R.grad.y * dy);
  vec4 lit;
  if (R.persp) {
    h = max(h, vec4(0.1 * R.h));
    float range = 1.0 / R.inv_range;
    vec4 zs = stored * range + (R.near + R.bias * range); /* the stored distance, plus the bias */
    lit = max(step(1.0, h * zs), step(1.0, stored));
  }
  else {
    lit = step(min((h - R.near) * R.inv_range - R.bias, vec4(1.0)), stored); /* stored < ref: 0 */
  }
  return lit;
}

/* bilinear percentage-closer tap at a fractional texel position: one textureGather of the 2 x 2 texels
 * (gather_lit: the same comparisons as tap's) where they are on the map, else four taps (off-map texels lit) */
float tap_bilinear(Receiver R, vec2 c, int size)
{
  vec2 base = floor(c);
  vec2 f = c - base;
  ivec2 b = ivec2(base);
  if (all(greaterThanEqual(b, ivec2(0))) && all(lessThan(b + 1, ivec2(size)))) {
    vec4 lit = gather_lit(R, b, 0, 0, 1.0 / float(size)); /* (0, 1), (1, 1), (1, 0), (0, 0) */
    return mix(mix(lit.w, lit.z, f.x), mix(lit.x, lit.y, f.x), f.y);
  }
  float t00 = tap(R, b, size);
  float t10 = tap(R, b + ivec2(1, 0), size);
  float t01 = tap(R, b + ivec2(0, 1), size);
  float t11 = tap(R, b + ivec2(1, 1), size);
  return mix(mix(t00, t10, f.x), mix(t01, t11, f.x), f.y);
}

/* N x N bilinear samples one texel apart = an (N+1)^2 texel footprint with tent edge weights */
/* The filters take `run_filter`: a pixel with nothing to compare runs zero loop iterations, so a
 * block of such pixels skips the loop entirely (a software rasteriser masks branches but
 * leaves a loop as soon as no pixel of the block needs another iteration). */

float filter_pcf(Receiver R, int n, int size, bool run_filter)
{
  if (n < 1) {
    return 1.0;
  }
  int last = run_filter ? n : -1;
  vec2 lo = R.c - 0.5 * float(n - 1);
  vec2 base = floor(lo);
  vec2 f = lo - base;
  ivec2 b = ivec2(base);
  float sum = 0.0;
  for (int j = 0; j <= last; j++) {
    float wy = (j == 0) ? 1.0 - f.y : ((j == n) ? f.y : 1.0);
    for (int i = 0; i <= last; i++) {
      float wx = (i == 0) ? 1.0 - f.x : ((i == n) ? f.x : 1.0);
      sum += wx * wy * tap(R, b + ivec2(i, j), size);
    }
  }
  return run_filter ? sum / float(n * n) : 1.0;
}

mat2 pixel_rotation()
{
  /* interleaved gradient noise: a per-pixel angle, stable from frame to frame */
  float a = 6.2831853 * fract(52.9829189 * fract(dot(gl_FragCoord.xy, vec2(0.06711056, 0.00583715))));
  float s = sin(a), c = cos(a);
  return mat2(c, s, -s, c);
}

float filter_poisson(Receiver R, float radius, int size, bool run_filter)
{
  mat2 rot = pixel_rotation();
  float sum = 0.0;
  int taps = run_filter ? POISSON_TAPS : 0;
  for (int k = 0; k < taps; k++) {
    sum += tap_bilinear(R, R.c + rot * POISSON[k] * radius, size);
  }
  return run_filter ? sum / float(POISSON_TAPS) : 1.0;
}

float filter_pcss(Receiver R, float light_radius, bool sun, float min_radius, int size, bool run_filter)
{
  /* blocker search: the region of the map the light's disc covers as seen from the receiver */
  float search;
  if (sun) {
    search = light_radius * (R.z - R.near) / R.texel;
  }
  else {
    search = light_radius * (R.z - R.near) / max(R.z, 1e-6) / (R.texel / max(R.z, 1e-6) * R.near);
  }
  search = clamp(search, min_radius, PCSS_MAX_RADIUS);
  mat2 rot = pixel_rotation();
  float blocker_sum = 0.0;
  float blockers = 0.0;
  int taps = run_filter ? POISSON_TAPS : 0;
  for (int k = 0; k < taps; k++) {
    ivec2 t = ivec2(floor(R.c + rot * POISSON[k] * search + 0.5));
    float stored;
    if (tap_depth(R, t, size, stored) < 0.5) { /* one fetch: the comparison's depth is the blocker's */
      blocker_sum += R.near + stored / R.inv_range;
      blockers += 1.0;
    }
  }
  if (blockers == 0.0) {
    return 1.0;
  }
  float zb = blocker_sum / blockers;
  /* similar triangles: penumbra width at the receiver, world units, then texels */
  float penumbra = sun ? 2.0 * light_radius * (R.z - zb) : 2.0 * light_radius * (R.z - zb) / max(zb, 1e-6);
  float radius = clamp(0.5 * penumbra / R.texel, min_radius, PCSS_MAX_RADIUS);
  return filter_poisson(R, radius, size, run_filter);
}
