/* What a surface looks like at a fragment, shared by the G-buffer pass and the transparency pass:
 * the material image's colour, filtered here with texelFetch so the result does not depend on a
 * sampler's state.  Reads: albedo_image, image_mode (1 bilinear, 2 closest texel).
 */
vec3 image_texel(ivec2 t, ivec2 size)
{
  t = ((t % size) + size) % size; /* repeat, for negative coordinates too */
  return texelFetch(albedo_image, t, 0).rgb;
}

vec3 sample_image(vec2 st)
{
  ivec2 size = textureSize(albedo_image, 0);
  vec2 f = st * vec2(size);
  if (image_mode == 2) {
    return image_texel(ivec2(floor(f)), size);
  }
  f -= 0.5;
  ivec2 i = ivec2(floor(f));
  vec2 w = f - floor(f);
  vec3 a = mix(image_texel(i, size), image_texel(i + ivec2(1, 0), size), w.x);
  vec3 b = mix(image_texel(i + ivec2(0, 1), size), image_texel(i + ivec2(1, 1), size), w.x);
  return mix(a, b, w.y);
}

