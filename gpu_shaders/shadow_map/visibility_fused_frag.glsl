/* Shadow-map visibility pass, the one-pass path (setting one_pass, the default): one full-screen
 * draw evaluates PASS_LIGHTS lights (light_first, light_first + 1, ...) and writes one output
 * per light (out_vis0, out_vis1, ...).  The filters, slot lookup and bias are those of
 * visibility_lib.glsl, with three differences in how they are computed, none in what:
 *
 * - the G-buffer is read once for all the pass's lights;
 * - a pixel that needs no comparison for a light (no surface, facing away from it, outside a
 *   spot's cone or behind an area light's emitter, where the composite gives it no light from
 *   that light, no slot, or a footprint off the map) skips that light's set-up and filter in
 *   a branch (llvmpipe skips a branch no pixel of a block takes; GPUs skip whole warps);
 * - the receiver plane's depth gradient is the plane's own (closed form, from the normal in the
 *   slot's frame, slot_frames), not two extra projections of tangent points;
 * - FILTER_PCF reads its (N+1)^2 texels in 2 x 2 blocks with textureGather, (N/2 + 1)^2
 *   gathers for an N x N kernel, comparing each texel with the receiver plane at that texel
 *   as the per-texel tap does (a footprint that runs off the layer takes the per-texel taps,
 *   which read off-map texels as lit).
 *
 * Outside a spot's cone the layer reads 1 here where the per-light path compares anyway; the
 * composite multiplies both by a falloff of zero, so the pictures are the same.
 */

/* SlotFrame, SlotFrameBlock (slot_frames): generated from SLOT_FRAME_BLOCK in passes/shadow_map/iface.py */

#if FILTER == FILTER_PCF || FILTER == FILTER_PCSS /* PCSS: for the lights of pcf_lights */
/* tent weight of texel i of an (n+1)-texel footprint row; 0 past its end (a gather's spare column) */
float pcf_weight(int i, int n, float f)
{
  return (i == 0) ? 1.0 - f : ((i == n) ? f : ((i > n) ? 0.0 : 1.0));
}

float gather_block(Receiver R, ivec2 b, int i, int j, int n, vec2 f, float inv_size)
{
  vec4 lit = gather_lit(R, b, i, j, inv_size);
  float wx0 = pcf_weight(i, n, f.x), wx1 = pcf_weight(i + 1, n, f.x);
  float wy0 = pcf_weight(j, n, f.y), wy1 = pcf_weight(j + 1, n, f.y);
  return dot(lit, vec4(wx0 * wy1, wx1 * wy1, wx1 * wy0, wx0 * wy0));
}

/* N x N bilinear PCF (filter_pcf's weights and comparisons) by 2 x 2 gathers.  No early
 * return here or in light_visibility: llvmpipe runs the code after a return for a block whose
 * pixels have all returned, but skips an if-branch that none of them takes. */
float filter_pcf_gather(Receiver R, int n, int size)
{
  vec2 lo = R.c - 0.5 * float(n - 1);
  vec2 base = floor(lo);
  vec2 f = lo - base;
  ivec2 b = ivec2(base);
  float v;
  /* the footprint b .. b + n (a gather block may read one texel more, weighted 0) */
  if (any(lessThan(b, ivec2(0))) || any(greaterThanEqual(b + ivec2(n + 1), ivec2(size)))) {
    v = filter_pcf(R, n, size, true); /* off-map texels read as lit */
  }
  else {
    float inv_size = 1.0 / float(size);
    int last = n - (n % 2); /* first texel of the last 2 x 2 block in each direction */
    float sum = 0.0;
    for (int j = 0; j <= last; j += 2) {
      for (int i = 0; i <= last; i += 2) {
        sum += gather_block(R, b, i, j, n, f, inv_size);
      }
    }
    v = sum / float(n * n);
  }
  return v;
}
#endif

/* The receiver as seen from slot `slot`: lookup point, h, the plane's gradient and the bias */
Receiver receiver(int slot, vec3 p, vec3 n, vec3 light_pos, float tan_t, float fsize)
{
  SlotData S = shadow_data.slots[slot];
  SlotFrame F = slot_frames.frames[slot];
  Receiver R;
  R.persp = (S.perspective != 0.0);
  R.near = S.near;
  R.inv_range = S.inv_range;
  R.layer = int(S.layer);

  /* world size of one texel at the receiver, then the normal-offset lookup point */
  float z0 = dot(S.axis.xyz, p) + S.axis.w;
  float texel = S.texel_const + S.texel_per_dist * max(z0, 0.0);
  vec3 q = p + n * (normal_offset * texel);
  R.z = dot(S.axis.xyz, q) + S.axis.w;
  R.texel = max(S.texel_const + S.texel_per_dist * max(R.z, 0.0), 1e-12);
  vec3 a0 = project_slot(S, q, fsize, R.persp);

  /* the tangent plane through q, n . (x - q) = 0, seen from the slot: an orthographic slot's
   * distance d changes by -(n.right, n.up) / (n.axis) per unit of view x, y; a perspective
   * slot's 1 / d by (n.right, n.up) / (n . (q - light)) per unit of x / d, y / d.  right.w
   * (texels per such unit) turns both into per-texel gradients. */
  vec2 nxy = vec2(dot(n, F.right.xyz), dot(n, F.up.xyz));
  vec3 to_q = q - light_pos;
  float denom = R.persp ? dot(n, to_q) : -dot(n, S.axis.xyz);
  float cos_axis = R.persp ? denom * inversesqrt(max(dot(to_q, to_q), 1e-24)) : denom;
  vec2 grad = (abs(cos_axis) > 1e-8) ? nxy / (denom * F.right.w) : vec2(0.0);
  set_receiver_plane(R, a0, grad, tan_t);
  return R;
}

/* visibility of one slot at p (1 = lit), the slot drawn from `eye` (a sun's: unused): the receiver
 * set-up and the filter (PCSS with a light of `radius`; PCF where `pcf`: its penumbra is under pcf_below
 * pixels, see ShadowMap._pcf_lights) */
float slot_visibility(int slot, vec3 p, vec3 n, vec3 eye, bool sun, float tan_t, float radius, bool pcf)
{
  float fsize = float(map_size);
  Receiver R = receiver(slot, p, n, eye, tan_t, fsize);
  float v = 1.0;
  /* a filter footprint entirely off the map finds no caster: lit, nothing to filter */
  float reach = FILTER_REACH + 2.0;
  if (all(greaterThan(R.c, vec2(-reach))) && all(lessThan(R.c, vec2(fsize + reach)))) {
#if FILTER == FILTER_HARD
    v = tap(R, ivec2(floor(R.c + 0.5)), map_size);
#elif FILTER == FILTER_PCF
    v = filter_pcf_gather(R, kernel, map_size);
#elif FILTER == FILTER_POISSON
    v = filter_poisson(R, 0.5 * float(kernel), map_size, true);
#else
    /* pcf is the same for every pixel of the draw: llvmpipe runs one side only */
    if (pcf) {
      v = filter_pcf_gather(R, kernel, map_size);
    }
    else {
      v = filter_pcss(R, radius, sun, 0.5 * float(kernel), map_size, true);
    }
#endif
    v = (isnan(v) || isinf(v)) ? 1.0 : clamp(v, 0.0, 1.0);
  }
  return v;
}

/* A light large for its distance (LAYOUT_SAMPLES, slots.sample_slots): cube faces from each of up
 * to 6 points of its shape (faces_xy, faces_z: a point's first slot * 64 + the mask of its faces that
 * have one; slot_frames.frames[slot].origin is the point), each point weighed by its share of the
 * light the pixel receives, as the soft shadow volumes weigh theirs (resolve_frag.glsl): cos_r / d^2
 * for a sphere's point, cos_r cos_e / d^2 for an area light's.  Each map is filtered for the part of
 * the light around its point (PCSS with radius / sqrt(count)), so the points' steps blend; a face
 * without a slot holds no caster: lit. */
float sampled_visibility(LightSlots ls, vec3 p, vec3 n, LightData L)
{
  bool area = (L.position.w == LIGHT_AREA);
  int count = 0;
  for (int j = 0; j < 6; j++) {
    count += (((j < 4) ? ls.faces_xy[j] : ls.faces_z[j - 4]) >= 0) ? 1 : 0;
  }
  float radius = L.radius * inversesqrt(float(max(count, 1)));
  float sum = 0.0;
  float total = 0.0;
  for (int j = 0; j < 6; j++) {
    int code = (j < 4) ? ls.faces_xy[j] : ls.faces_z[j - 4];
    if (code >= 0) {
      int first = code / 64;
      int mask = code % 64;
      vec3 origin = slot_frames.frames[first].origin.xyz;
      vec3 d = origin - p;
      float dist2 = max(dot(d, d), 1e-12);
      vec3 l = d * inversesqrt(dist2);
      float cos_r = dot(n, l);
      float g = max(cos_r, 0.0) / dist2 * (area ? max(-dot(l, L.direction.xyz), 0.0) : 1.0);
      if (g > 0.0) {
        /* the cube face of p seen from the point: the major axis of p - origin */
        vec3 m = abs(d);
        int face = (m.x >= m.y && m.x >= m.z) ? ((d.x <= 0.0) ? 0 : 1) :
                                                 ((m.y >= m.z) ? ((d.y <= 0.0) ? 2 : 3) : ((d.z <= 0.0) ? 4 : 5));
        float v = 1.0;
        if (((mask >> face) & 1) != 0) {
          int slot = first + bitCount(mask & ((1 << face) - 1));
          float cos_t = max(cos_r, 1e-4);
          float tan_t = min(sqrt(max(1.0 - cos_t * cos_t, 0.0)) / cos_t, MAX_TAN);
          v = slot_visibility(slot, p, n, origin, false, tan_t, radius, false);
        }
        sum += g * v;
        total += g;
      }
    }
  }
  return (total > 0.0) ? sum / total : 1.0;
}

/* visibility of light `li` at a surface point p with unit normal n (1 = lit); `pcf`: a constant per output
 * (PCF_MASK), so only one filter is compiled into each light's code */
float light_visibility(int li, vec3 p, vec3 n, bool pcf)
{
  LightData L = light_data.lights[li];
  bool sun = (L.position.w == LIGHT_SUN);
  vec3 d_light = L.position.xyz - p;
  vec3 to_light = sun ? -L.direction.xyz : d_light * inversesqrt(max(dot(d_light, d_light), 1e-24));
  float ndotl = dot(n, to_light);
  float emit = dot(-to_light, L.direction.xyz);
  /* facing away: 0 (Lambert is zero there anyway); where the composite's falloff is zero
   * (outside a spot's cone, behind an area light): 1, nothing to compare */
  bool unlit = (L.position.w == LIGHT_SPOT && emit <= L.direction.w) || (L.position.w == LIGHT_AREA && emit <= 0.0);
  float v = (ndotl <= 0.0) ? 0.0 : 1.0;
  if (ndotl > 0.0 && !unlit) {
    int slot = slot_of_light(li, p, L.position.xyz);
#if SAMPLED_LIGHTS /* some light of the draw has maps from points of its shape (a define: else not compiled) */
    if (shadow_data.lights[li].slot_layout == LAYOUT_SAMPLES) {
      v = sampled_visibility(shadow_data.lights[li], p, n, L);
    }
    else
#endif
    if (slot >= 0) {
      float cos_t = max(ndotl, 1e-4);
      float sin_t = sqrt(max(1.0 - cos_t * cos_t, 0.0));
      float tan_t = min(sin_t / cos_t, MAX_TAN);
      v = slot_visibility(slot, p, n, L.position.xyz, sun, tan_t, L.radius, pcf);
      /* a sun's cascades: in the band before a cascade's end, mixed with the next one */
      int next;
      float w = cascade_blend(li, p, next);
      if (w > 0.0) {
        v = mix(v, slot_visibility(next, p, n, L.position.xyz, sun, tan_t, L.radius, pcf), w);
      }
    }
  }
  return v;
}

bool inside(ivec4 box, ivec2 px)
{
  return all(greaterThanEqual(px, box.xy)) && all(lessThan(px, box.xy + box.zw));
}

void main()
{
  ivec2 px = ivec2(gl_FragCoord.xy);
  vec4 p = texelFetch(g_position, px, 0);
  vec3 n_raw = texelFetch(g_normal, px, 0).xyz;
  vec3 n = (dot(n_raw, n_raw) > 0.0) ? normalize(n_raw) : vec3(0.0, 0.0, 1.0);
  /* one output per light of the draw (PASS_LIGHTS is at most 6: Blender's colour slots) */
  /* outside a light's footprint (slot_frames.footprint: where its casters' shadow can fall on
   * screen, shadow_footprint() in passes/shadow_map/slots.py) nothing can shadow: lit, no lookup */
#define LIGHT_VISIBILITY(i) \
  ((p.w != 0.0 && inside(slot_frames.footprint[light_first + i], px)) ? \
       light_visibility(light_first + i, p.xyz, n, ((PCF_MASK >> i) & 1) != 0) : \
       1.0)
  out_vis0 = LIGHT_VISIBILITY(0);
#if PASS_LIGHTS > 1
  out_vis1 = LIGHT_VISIBILITY(1);
#endif
#if PASS_LIGHTS > 2
  out_vis2 = LIGHT_VISIBILITY(2);
#endif
#if PASS_LIGHTS > 3
  out_vis3 = LIGHT_VISIBILITY(3);
#endif
#if PASS_LIGHTS > 4
  out_vis4 = LIGHT_VISIBILITY(4);
#endif
#if PASS_LIGHTS > 5
  out_vis5 = LIGHT_VISIBILITY(5);
#endif
}
