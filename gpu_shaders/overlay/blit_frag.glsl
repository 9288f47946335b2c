/* Overlay blit: the renderer's output into the framebuffer Blender has bound for us.
 *
 * mode 0, Replace (Live Overlay in Blender's overlay buffer, or an offscreen): the linear
 *   RGBA16F frame sRGB-encoded, opaque times `opacity`.  Colour management: the image holds
 *   scene-linear Rec.709 values, the PNG of scripts/render.py their IEC 61966-2-1 encoding.
 *   Blender sets the builtin uniform `srgbTarget` when the bound framebuffer stores sRGB (the
 *   3D view's overlay buffer does: the hardware encodes on write), so the shader writes linear
 *   values there and encodes itself into plain 8-bit targets.  Either way the stored bytes
 *   equal the PNG's.
 * mode 1, Rendered shading (RenderEngine.view_draw): scene-linear colour, opaque; Blender's
 *   viewport applies the scene's view transform and draws its overlays on top.
 * mode 2, Shadows over Blender's shading: `image` is the R16F shadow and AO factor f; the
 *   output is (0, 0, 0, 1 - f') with f' = 1 - opacity (1 - f).  The caller writes alpha only
 *   with 'ALPHA' blending, so a stored alpha a becomes 1 - (1 - a) f': Blender's display
 *   shader then draws colour x (1 - alpha) + overlay, i.e. its own shading times f' under
 *   whatever it drew in the overlay buffer before (see blender/overlay.py).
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
  vec4 texel = texelFetch(image, px, 0);
  if (mode == 2) {
    float f = clamp(texel.r, 0.0, 1.0);
    out_color = vec4(0.0, 0.0, 0.0, opacity * (1.0 - f));
    return;
  }
  if (mode == 1) {
    out_color = vec4(max(texel.rgb, vec3(0.0)), 1.0);
    return;
  }
  vec3 c = clamp(texel.rgb, 0.0, 1.0);
  out_color = vec4(srgbTarget ? c : linear_to_srgb(c), opacity);
}
