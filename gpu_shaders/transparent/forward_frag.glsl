/* Transparency pass, fragment stage: one blended surface, lit and composited over the frame.
 *
 * A blended material (Blender's Blended render method, or a constant Alpha below 1) is not in the
 * G-buffer: it is drawn here after the composite, object by object from the farthest to the
 * nearest (passes/transparent.py), depth-tested against the G-buffer's depth so what stands in
 * front of it hides it, and blended premultiplied:  frame = colour * a + frame * (1 - a).
 * Its colour is the composite's lighting model (composite/lighting_lib.glsl) unshadowed, plus its
 * emission; a = the constant opacity, or the alpha image's at the UVs (use_alpha_tex).
 * Settings (push constants, FORWARD_PUSH_CONSTANTS in passes/transparent.py).
 */
void main()
{
  vec3 n = normalize(world_nor);
  if (!gl_FrontFacing) {
    n = -n;
  }
  vec3 albedo = (image_mode == 3) ? vertex_color : (image_mode != 0) ? sample_image(tex_uv) : base_color;
  float a = clamp(use_alpha_tex != 0 ? sample_alpha(tex_uv) : opacity, 0.0, 1.0);
  vec3 irradiance = light_data.ambient.rgb;
  for (int i = 0; i < light_data.light_count; i++) {
    irradiance += light_irradiance(light_data.lights[i], world_pos, n);
  }
  vec3 emitted = (surface > 0 && surface < MAX_EMITTERS) ? emission_data.emission[surface].rgb : vec3(0.0);
  out_color = vec4((albedo * irradiance + emitted) * a, a);
}
