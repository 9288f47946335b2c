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
 * pixel (noise .b) and spread as s^SAMPLE_DISTRIBUTION_POWER so close occluders get more
 * steps.
 *
 * Normalisation (our change to XeGTAO, which divides by the slice count): one slice's
 * unoccluded integral proj_len * (cos n + n sin n) averages to 1 only over all slice
 * angles, and for a grazing view of a flat floor single slices range over 0.4 .. 1.5.
 * Dividing by the sum of the same integral with nothing occluded (a ratio estimator)
 * makes an open surface exactly 1 with any slice count and keeps raw values in [0, 1],
 * so no clamp biases the blur; it converges to the same value as slices grow.
 *
 * Settings (push constants): ao_scale, slices, steps, noise_side, radius.
 */
#define COLUMN_THICKNESS 0.25          /* solid depth behind a visible sample, in radii */
#define SAMPLE_DISTRIBUTION_POWER 1.5  /* step spacing: s^1.5 puts more steps near the pixel */
#define MIN_STEP_PIXELS 1.3            /* XeGTAO's pixel-too-close threshold: skip the pixel itself */
#define MIN_SCREEN_RADIUS 1.0          /* a radius under one pixel resolves nothing: open */
#define MAX_BLEND_PIXELS 2.0           /* see slice_point */

/* The surface point seen at the exact (sub-pixel) slice position `sp` (full-resolution
 * pixels), in view space; false where that pixel shows the background.
 * Rounding to texel centres moves samples off the slice plane, and on a grazing floor an
 * off-slice point of the same plane can sit above the slice's tangent line: false
 * occlusion that grows with the step count.  Bilinear interpolation of the four
 * surrounding world positions stays on a planar surface (whatever the shading normals
 * say); across a depth discontinuity the mix would float in mid-air, so when a tap is
 * background or the mix lies more than MAX_BLEND_PIXELS footprints from the nearest
 * texel's point, that point is used as is. */
bool slice_point(vec2 sp, out vec3 q)
{
  vec2 st = sp - 0.5;
  ivec2 base = ivec2(floor(st));
  vec2 f = st - vec2(base);
  ivec2 hi = ivec2(view_data.size.xy) - 1;
  vec4 p00 = texelFetch(g_position, clamp(base, ivec2(0), hi), 0);
  vec4 p10 = texelFetch(g_position, clamp(base + ivec2(1, 0), ivec2(0), hi), 0);
  vec4 p01 = texelFetch(g_position, clamp(base + ivec2(0, 1), ivec2(0), hi), 0);
  vec4 p11 = texelFetch(g_position, clamp(base + ivec2(1, 1), ivec2(0), hi), 0);
  vec4 nearest = (f.y < 0.5) ? ((f.x < 0.5) ? p00 : p10) : ((f.x < 0.5) ? p01 : p11);
  if (nearest.w == 0.0) {
    return false;
  }
  q = to_view_point(nearest.xyz);
  if (p00.w * p10.w * p01.w * p11.w != 0.0) {
    vec3 blend = to_view_point(mix(mix(p00.xyz, p10.xyz, f.x), mix(p01.xyz, p11.xyz, f.x), f.y));
    if (distance(blend, q) < MAX_BLEND_PIXELS / pixels_per_unit(q)) {
      q = blend;
    }
  }
  return true;
}

void main()
{
  ivec2 ao_px = ivec2(gl_FragCoord.xy);
  ivec2 g_px = gbuffer_texel(ao_px, ao_scale);
  vec4 world = texelFetch(g_position, g_px, 0);
  if (world.w == 0.0) {
    out_ao = 1.0;
    return;
  }
  vec3 p = to_view_point(world.xyz);
  vec3 v = view_vector(p);
  vec3 nrm = safe_normalize(to_view_dir(texelFetch(g_normal, g_px, 0).xyz), v);

  float screen_radius = radius * pixels_per_unit(p); /* full-resolution pixels */
  if (screen_radius < MIN_SCREEN_RADIUS) {
    out_ao = 1.0;
    return;
  }
  vec4 noise = texelFetch(noise_tex, ao_px % noise_side, 0);
  float slice_jitter = noise.a; /* stratified in [0, 1) over the noise tile */
  float step_jitter = noise.b;

  float min_s = MIN_STEP_PIXELS / screen_radius;
  vec2 center = vec2(g_px) + 0.5;

  float visibility = 0.0;
  float open_weight = 0.0;
  for (int slice = 0; slice < slices; slice++) {
    float phi = (float(slice) + slice_jitter) * (PI / float(slices));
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
    float low_cos0 = cos(n + HALF_PI);
    float low_cos1 = cos(n - HALF_PI);
    float horizon_cos0 = low_cos0;
    float horizon_cos1 = low_cos1;

    for (int step = 0; step < steps; step++) {
      float s = (float(step) + step_jitter) / float(steps);
      s = pow(s, SAMPLE_DISTRIBUTION_POWER) + min_s;
      vec2 offset = s * screen_radius * omega;
      for (int side = 0; side < 2; side++) {
        vec2 sp = center + (side == 0 ? offset : -offset);
        vec3 q;
        if (!inside_gbuffer(ivec2(floor(sp))) || !slice_point(sp, q)) {
          continue; /* off screen or background: nothing known there */
        }
        vec3 delta = q - p;
        float dist = length(delta);
        if (dist < MIN_VIEW_DEPTH) {
          continue;
        }
        if (dist > radius) {
          /* beyond the radius: the solid column behind the sample (along the view ray u)
           * occludes where it enters the radius sphere, if it does within its thickness */
          vec3 u = is_perspective() ? normalize(q) : vec3(0.0, 0.0, -1.0);
          float b = dot(delta, u);
          float disc = b * b - (dist * dist - radius * radius);
          if (b >= 0.0 || disc <= 0.0) {
            continue; /* the ray behind the sample misses the sphere */
          }
          float t_enter = -b - sqrt(disc);
          if (t_enter > COLUMN_THICKNESS * radius) {
            continue;
          }
          delta += t_enter * u;
          dist = radius;
        }
        float shc = dot(delta / dist, v);
        if (side == 0) {
          horizon_cos0 = max(horizon_cos0, shc);
        }
        else {
          horizon_cos1 = max(horizon_cos1, shc);
        }
      }
    }

    /* horizon angles (h0 on the -omega side is negative), clamped to the normal's hemisphere */
    float h0 = -acos(clamp(horizon_cos1, -1.0, 1.0));
    float h1 = acos(clamp(horizon_cos0, -1.0, 1.0));
    h0 = n + clamp(h0 - n, -HALF_PI, HALF_PI);
    h1 = n + clamp(h1 - n, -HALF_PI, HALF_PI);

    /* closed-form integral of cos(theta - n) * |sin(theta)| over each visible arc */
    float sin_n = sin(n);
    float iarc0 = (cos_n + 2.0 * h0 * sin_n - cos(2.0 * h0 - n)) * 0.25;
    float iarc1 = (cos_n + 2.0 * h1 * sin_n - cos(2.0 * h1 - n)) * 0.25;
    visibility += proj_len * (iarc0 + iarc1);
    open_weight += proj_len * (cos_n + n * sin_n); /* the same integral with nothing occluded */
  }
  out_ao = (open_weight > 0.0) ? clamp(visibility / open_weight, 0.0, 1.0) : 1.0;
}
