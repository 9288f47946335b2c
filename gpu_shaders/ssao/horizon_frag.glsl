/* SSAO, horizon mode: ground-truth-based AO (GTAO, Jimenez et al. 2016), structured
 * like Intel's XeGTAO reference (github.com/GameTechDev/XeGTAO, MIT) but written here.
 *
 * The hemisphere above a pixel is cut into `slices` planes that all contain the view
 * vector V (rotated per pixel by the tiled noise).  In each slice the occluded part is
 * bounded by two horizons, one to each side of V along the slice's screen direction:
 * marching `steps` depth samples outwards and keeping the highest elevation (largest
 * cos(angle to V)) finds them.  Between the horizons the visible arc is integrated
 * analytically against the cosine lobe of the normal projected into the slice, so the
 * estimate converges to the cosine-weighted visibility that the ray-traced reference
 * measures (1 = open), with far fewer samples than the hemisphere kernel needs.
 *
 * Terms (as in XeGTAO):
 *   omega            screen direction of the slice, (cos phi, sin phi); gl_FragCoord and
 *                    view space both have +y up, so it is also the view-space direction
 *   ortho_dir        omega made perpendicular to V: the slice plane is span(V, ortho_dir)
 *   axis             the slice plane's normal
 *   proj_n, proj_len the normal projected into the slice plane, and its length (the
 *                    share of the cosine lobe this slice carries)
 *   n                signed angle from V to proj_n inside the slice
 *   horizon_cos0/1   cosine of the horizon angle on the +omega / -omega side; starts at
 *                    the "low horizon" cos(n +- pi/2), the tangent plane of the surface
 *   h0, h1           horizon angles, clamped to the normal's hemisphere [n - pi/2, n + pi/2]
 *   iarc             the closed-form cosine-weighted integral of one side's visible arc
 *
 * Distance limit and thickness (our choices, measured against the ray-traced reference,
 * which counts a ray as blocked by anything within `radius`):
 * - a visible sample within the radius raises the horizon at full weight: a hard cutoff
 *   like the reference's (XeGTAO instead fades samples over the outer 61.5 % of the
 *   radius, which left contact shadows too light here: mean error 0.012 vs 0.005 on spot);
 * - a visible sample beyond the radius is not simply ignored: the view ray behind it is
 *   taken as solid for COLUMN_THICKNESS * radius (a finite-thickness height field), and
 *   where that column enters the radius sphere around P it occludes.  This finds
 *   occluders hidden behind the visible surface, such as the overhang of the
 *   dodecahedron over the floor (mean error 0.010 -> 0.006), while a thin column does not
 *   darken the floor seen past a silhouette.  The entry point moves continuously onto the
 *   visible sample as that sample enters the sphere, so the cutoff does not pop.
 * Samples off screen or on the background are skipped.  Step positions are jittered per
 * pixel (noise .b) and spread as s^1.5 so close occluders get more
 * steps.
 *
 * Normalisation (our change to XeGTAO, which divides by the slice count): one slice's
 * unoccluded integral proj_len * (cos n + n sin n) averages to 1 only over all slice
 * angles, and for a grazing view of a flat floor single slices range over 0.4 .. 1.5.
 * Dividing by the sum of the same integral with nothing occluded (a ratio estimator)
 * makes an open surface exactly 1 with any slice count and keeps raw values in [0, 1],
 * so no clamp biases the blur; it converges to the same value as slices grow.
 *
 * Interleaved sampling (`interleave` 1): the 2x2 block's four pixels share 4 x `slices`
 * slice angles, the pixel in slot b = (x & 1) + 2 (y & 1) taking b, b + 4, ...: each
 * marches `slices` of them (a quarter of the block's taps), and the blur, whose window
 * covers whole blocks, recombines them.
 *
 * Writes `out_ao` (the raw AO) and `out_packed` (see ssao_common).
 * Settings (push constants): ao_scale, slices, steps, interleave, noise_side, radius.
 */
#define COLUMN_THICKNESS 0.25          /* solid depth behind a visible sample, in radii */
/* step spacing: s^1.5 (as s sqrt(s)) puts more steps near the pixel */
#define MIN_STEP_PIXELS 1.3            /* XeGTAO's pixel-too-close threshold: skip the pixel itself */
#define MIN_SCREEN_RADIUS 1.0          /* a radius under one pixel resolves nothing: open */
#define MAX_BLEND_PIXELS 2.0           /* see tap_horizon */
#define NO_HORIZON -2.0                /* below every horizon cosine: a tap that raises none */

/* The cosine of the elevation (seen from `p`, against `v`) by which the tap at the exact
 * (sub-pixel) slice position `sp` (full-resolution pixels) raises its side's horizon, or
 * NO_HORIZON where it raises none (off screen, background, or beyond the radius with no
 * column reaching into it).
 *
 * The surface point there: rounding to texel centres moves samples off the slice plane,
 * and on a grazing floor an off-slice point of the same plane can sit above the slice's
 * tangent line: false occlusion that grows with the step count.  The four surrounding
 * depths (one textureGather) are interpolated bilinearly and the point at `sp` with that
 * depth is taken: window depth is affine on a plane, so the point lies on a planar surface
 * exactly (whatever the shading normals say).  Across a depth discontinuity the mix would
 * float in mid-air, so when a tap is background or the mix lies more than
 * MAX_BLEND_PIXELS footprints from the nearest texel's point, that point is used as is.
 *
 * Written without early exits: every test is a select.  llvmpipe (and any SIMD GPU) runs
 * all lanes through both sides of a divergent branch anyway, and the masks of a chain of
 * `continue`s cost more than computing both; this form took 40 % less time per pass. */
float tap_horizon(vec2 sp, vec3 p, vec3 v)
{
  vec2 st = sp - 0.5;
  vec2 base = floor(st);
  vec2 f = st - base;
  vec4 d = textureGather(g_depth, (base + 1.0) * view_data.size.zw);
  float d00 = d.w, d10 = d.z, d01 = d.x, d11 = d.y;
  vec2 pick = step(0.5, f);
  float nearest = mix(mix(d00, d10, pick.x), mix(d01, d11, pick.x), pick.y);
  vec3 q = view_point_from_depth(base + pick + 0.5, nearest);
  vec3 blend = view_point_from_depth(sp, mix(mix(d00, d10, f.x), mix(d01, d11, f.x), f.y));
  vec3 gap = blend - q;
  float reach = MAX_BLEND_PIXELS / pixels_per_unit_at_unit_depth();
  float depth_q = is_perspective() ? max(-q.z, MIN_VIEW_DEPTH) : 1.0;
  bool all_surface = max(max(d00, d10), max(d01, d11)) < 1.0;
  q = (all_surface && dot(gap, gap) < reach * reach * depth_q * depth_q) ? blend : q;
  bool valid = inside_gbuffer(ivec2(floor(sp))) && !is_background(nearest);

  vec3 delta = q - p;
  float dist2 = dot(delta, delta);
  valid = valid && dist2 >= MIN_VIEW_DEPTH * MIN_VIEW_DEPTH;
  float shc = dot(delta, v) * inversesqrt(max(dist2, 1e-30));
  /* beyond the radius: the column behind the sample, where it enters the radius sphere */
  vec3 u = is_perspective() ? q * inversesqrt(max(dot(q, q), 1e-30)) : vec3(0.0, 0.0, -1.0);
  float b = dot(delta, u);
  float disc = b * b - (dist2 - radius * radius);
  float t_enter = -b - sqrt(max(disc, 0.0));
  bool column = b < 0.0 && disc > 0.0 && t_enter <= COLUMN_THICKNESS * radius;
  float shc_column = dot(delta + t_enter * u, v) / radius;
  bool beyond = dist2 > radius * radius;
  shc = beyond ? shc_column : shc;
  return (valid && (!beyond || column)) ? shc : NO_HORIZON;
}

void main()
{
  ivec2 ao_px = ivec2(gl_FragCoord.xy);
  ivec2 g_px = gbuffer_texel(ao_px, ao_scale);
  float depth = texelFetch(g_depth, g_px, 0).r;
  if (is_background(depth)) {
    out_ao = 1.0;
    out_packed = PACKED_BACKGROUND;
    return;
  }
  vec3 p = view_point_from_depth(vec2(g_px) + 0.5, depth);
  vec3 v = view_vector(p);
  vec3 nrm = safe_normalize(to_view_dir(texelFetch(g_normal, g_px, 0).xyz), v);

  float screen_radius = radius * pixels_per_unit(p); /* full-resolution pixels */
  if (screen_radius < MIN_SCREEN_RADIUS) {
    out_ao = 1.0;
    out_packed = pack_ao(1.0, p, nrm);
    return;
  }
  vec4 noise = texelFetch(noise_tex, ao_px % noise_side, 0);
  float slice_jitter = noise.a; /* stratified in [0, 1) over the noise tile */
  float step_jitter = noise.b;

  float min_s = MIN_STEP_PIXELS / screen_radius;
  vec2 center = vec2(g_px) + 0.5;

  /* interleaved: this pixel takes slices slot, slot + 4, ... of the block's 4 x slices */
  int slot = 0;
  int stride = 1;
  if (interleave != 0) {
    slot = (ao_px.x & 1) + 2 * (ao_px.y & 1);
    stride = 4;
  }
  float slice_angle = PI / float(slices * stride);
  float visibility = 0.0;
  float open_weight = 0.0;
  for (int slice = 0; slice < slices; slice++) {
    float phi = (float(slice * stride + slot) + slice_jitter) * slice_angle;
    vec2 omega = vec2(cos(phi), sin(phi));

    /* the slice plane and the normal projected into it */
    vec3 dir = vec3(omega, 0.0);
    vec3 ortho_dir = dir - dot(dir, v) * v;
    vec3 axis = safe_normalize(cross(ortho_dir, v), vec3(0.0, 0.0, 1.0));
    vec3 proj_n = nrm - axis * dot(nrm, axis);
    float proj_len = length(proj_n);
    if (proj_len < 1e-6) {
      continue; /* the normal is perpendicular to this slice: it carries no cosine weight */
    }
    float sign_n = sign(dot(ortho_dir, proj_n));
    float cos_n = clamp(dot(proj_n, v) / proj_len, 0.0, 1.0);
    float n = sign_n * acos(cos_n);

    /* horizons start at the tangent plane ("low horizon") and rise with each occluder */
    float sin_n = sin(n);
    float low_cos0 = -sin_n; /* cos(n + pi/2) */
    float low_cos1 = sin_n;  /* cos(n - pi/2) */
    float horizon_cos0 = low_cos0;
    float horizon_cos1 = low_cos1;

    for (int step = 0; step < steps; step++) {
      float s = (float(step) + step_jitter) / float(steps);
      s = s * sqrt(s) + min_s; /* s^1.5 */
      vec2 offset = s * screen_radius * omega;
      horizon_cos0 = max(horizon_cos0, tap_horizon(center + offset, p, v));
      horizon_cos1 = max(horizon_cos1, tap_horizon(center - offset, p, v));
    }

    /* horizon angles (h0 on the -omega side is negative), clamped to the normal's hemisphere */
    float h0 = -acos(clamp(horizon_cos1, -1.0, 1.0));
    float h1 = acos(clamp(horizon_cos0, -1.0, 1.0));
    h0 = n + clamp(h0 - n, -HALF_PI, HALF_PI);
    h1 = n + clamp(h1 - n, -HALF_PI, HALF_PI);

    /* closed-form integral of cos(theta - n) * |sin(theta)| over each visible arc */
    float iarc0 = (cos_n + 2.0 * h0 * sin_n - cos(2.0 * h0 - n)) * 0.25;
    float iarc1 = (cos_n + 2.0 * h1 * sin_n - cos(2.0 * h1 - n)) * 0.25;
    visibility += proj_len * (iarc0 + iarc1);
    open_weight += proj_len * (cos_n + n * sin_n); /* the same integral with nothing occluded */
  }
  float ao = (open_weight > 0.0) ? clamp(visibility / open_weight, 0.0, 1.0) : 1.0;
  out_ao = ao;
  out_packed = pack_ao(ao, p, nrm);
}
