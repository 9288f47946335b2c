/* Shadow and AO factor: what the toolkit's shadows and AO do to a pixel, as one number.
 *
 *   factor = lum(composite) / lum(composite without visibility and AO)
 *
 * Both images come from the same composite pass, so the factor follows its lighting model:
 * for white lights it is exactly  ao * (ambient + sum_i L_i vis_i) / (ambient + sum_i L_i)
 * (the albedo cancels); for coloured lights the albedo weights the channels as the picture
 * does.  1 off surfaces (alpha 0) and where the lit-only pixel is black (nothing to darken).
 * The viewport multiplies Blender's own shading by it (blender/overlay.py).
 */
const vec3 LUMA = vec3(0.2126, 0.7152, 0.0722); /* Rec.709 */

void main()
{
  ivec2 px = ivec2(gl_FragCoord.xy);
  vec4 s = texelFetch(shaded, px, 0);
  vec4 p = texelFetch(plain, px, 0);
  float lit = dot(p.rgb, LUMA);
  float f = (p.a == 0.0 || lit <= 1e-6) ? 1.0 : clamp(dot(s.rgb, LUMA) / lit, 0.0, 1.0);
  out_factor = vec4(f, 0.0, 0.0, 1.0);
}
