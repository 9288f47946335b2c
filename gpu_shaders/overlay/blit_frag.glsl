/* Overlay blit: the renderer's linear RGBA16F image into the current framebuffer.
 *
 * Colour management: the image holds scene-linear Rec.709 values, and the PNG written by
 * scripts/render.py is their IEC 61966-2-1 (sRGB) encoding.  Blender sets the builtin
 * uniform `srgbTarget` when the bound framebuffer stores sRGB (the 3D view's overlay
 * buffer does: the hardware encodes on write), so the shader writes linear values there
 * and encodes itself into plain 8-bit targets (offscreens).  Either way the stored bytes
 * equal the PNG's.  The overlay is opaque (background included) times `opacity`.
 */
const float SRGB_LINEAR_LIMIT = 0.0031308;
const float SRGB_LINEAR_SLOPE = 12.92;
const float SRGB_GAMMA = 1.0 / 2.4;

vec3 linear_to_srgb(vec3 c)
{
  c = clamp(c, 0.0, 1.0);
  vec3 lo = c * SRGB_LINEAR_SLOPE;
  vec3 hi = 1.055 * pow(c, vec3(SRGB_GAMMA)) - 0.055;
  return mix(hi, lo, vec3(lessThanEqual(c, vec3(SRGB_LINEAR_LIMIT))));
}

void main()
{
  ivec2 size = textureSize(image, 0);
  ivec2 px = clamp(ivec2(uv * vec2(size)), ivec2(0), size - 1);
  vec3 c = clamp(texelFetch(image, px, 0).rgb, 0.0, 1.0);
  out_color = vec4(srgbTarget ? c : linear_to_srgb(c), opacity);
}
