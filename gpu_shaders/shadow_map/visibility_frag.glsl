/* Shadow-map visibility pass, the per-light path (setting one_pass off): one full-screen draw
 * per light writes that light's layer.  The filters, the slot lookup and the bias are in
 * visibility_lib.glsl; the receiver plane here comes from projecting two tangent points. */
void main()
{
  /* No early returns: every pixel runs the set-up, and `run_filter` says whether it filters.  The
   * result is chosen at the end: background 1, facing away 0, no caster in the slot 1. */
  ivec2 px = ivec2(gl_FragCoord.xy);
  vec4 p = texelFetch(g_position, px, 0);
  bool surface = (p.w != 0.0);
  LightData L = light_data.lights[light_index];
  bool sun = (L.position.w == LIGHT_SUN);

  vec3 n_raw = texelFetch(g_normal, px, 0).xyz;
  vec3 n = (dot(n_raw, n_raw) > 0.0) ? normalize(n_raw) : vec3(0.0, 0.0, 1.0);
  vec3 d_light = L.position.xyz - p.xyz;
  vec3 to_light = sun ? -L.direction.xyz : d_light * inversesqrt(max(dot(d_light, d_light), 1e-24));
  float ndotl = dot(n, to_light);
  float cos_t = max(ndotl, 1e-4);
  float sin_t = sqrt(max(1.0 - cos_t * cos_t, 0.0));
  float tan_t = min(sin_t / cos_t, MAX_TAN);

  int slot = slot_of_light(light_index, p.xyz, L.position.xyz);
  SlotData S = shadow_data.slots[max(slot, 0)];
  Receiver R;
  R.persp = (S.perspective != 0.0);
  R.near = S.near;
  R.inv_range = S.inv_range;
  R.layer = int(S.layer);
  float fsize = float(map_size);

  /* world size of one texel at the receiver, then the normal-offset lookup point */
  float z0 = dot(S.axis.xyz, p.xyz) + S.axis.w;
  float texel = S.texel_const + S.texel_per_dist * max(z0, 0.0);
  vec3 q = p.xyz + n * (normal_offset * texel);
  R.z = dot(S.axis.xyz, q) + S.axis.w;
  R.texel = max(S.texel_const + S.texel_per_dist * max(R.z, 0.0), 1e-12);

  /* receiver plane: h is affine in texel coordinates on the tangent plane through q */
  vec3 helper = (abs(n.z) < 0.9) ? vec3(0.0, 0.0, 1.0) : vec3(1.0, 0.0, 0.0);
  vec3 t1 = normalize(cross(n, helper));
  vec3 t2 = cross(n, t1);
  vec3 a0 = project_slot(S, q, fsize, R.persp);
  vec3 a1 = project_slot(S, q + t1 * R.texel, fsize, R.persp);
  vec3 a2 = project_slot(S, q + t2 * R.texel, fsize, R.persp);
  mat2 J = mat2(a1.xy - a0.xy, a2.xy - a0.xy);
  vec2 dh = vec2(a1.z - a0.z, a2.z - a0.z);
  float det = determinant(J);
  vec2 grad = (abs(det) > 1e-8) ? inverse(transpose(J)) * dh : vec2(0.0);
  set_receiver_plane(R, a0, grad, tan_t);

  /* a filter footprint entirely off the map finds no caster: lit, nothing to filter */
  float reach = FILTER_REACH + 2.0;
  bool on_map = all(greaterThan(R.c, vec2(-reach))) && all(lessThan(R.c, vec2(fsize + reach)));
  bool run_filter = surface && ndotl > 0.0 && slot >= 0 && on_map;

  /* FILTER is a compile-time define: one shader per filter (a software rasteriser runs both
   * sides of a branch, so unused filters would cost as much as the used one) */
#if FILTER == FILTER_HARD
  float v = tap(R, ivec2(floor(R.c + 0.5)), map_size);
#elif FILTER == FILTER_PCF
  float v = filter_pcf(R, kernel, map_size, run_filter);
#elif FILTER == FILTER_POISSON
  float v = filter_poisson(R, 0.5 * float(kernel), map_size, run_filter);
#else /* PCF for a light of pcf_lights (bit 0: this one), its penumbra under pcf_below pixels */
  float v = ((pcf_lights & 1) != 0) ? filter_pcf(R, kernel, map_size, run_filter) :
                                      filter_pcss(R, L.radius, sun, 0.5 * float(kernel), map_size, run_filter);
#endif
  v = (isnan(v) || isinf(v)) ? 1.0 : clamp(v, 0.0, 1.0);
  if (!surface || slot < 0 || !on_map) {
    v = 1.0;
  }
  else if (ndotl <= 0.0) {
    v = 0.0; /* facing away: Lambert is zero there anyway */
  }
  out_vis = v;
}
