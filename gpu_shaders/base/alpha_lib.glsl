/* The opacity of a cut-out or blended surface: its alpha image's alpha at the UVs, shared by the
 * G-buffer pass, the transparency pass and the shadow maps' cut-out depth pass.  Reads: alpha_tex.
 */
/* opacity of alpha_tex at st: bilinear between texel centres, repeating (as sample_image) */
float sample_alpha(vec2 st)
{
  ivec2 size = textureSize(alpha_tex, 0);
  vec2 f = st * vec2(size) - 0.5;
  ivec2 i = ivec2(floor(f));
  vec2 w = f - floor(f);
  float t00 = texelFetch(alpha_tex, ((i % size) + size) % size, 0).a;
  float t10 = texelFetch(alpha_tex, ((i + ivec2(1, 0)) % size + size) % size, 0).a;
  float t01 = texelFetch(alpha_tex, ((i + ivec2(0, 1)) % size + size) % size, 0).a;
  float t11 = texelFetch(alpha_tex, ((i + ivec2(1, 1)) % size + size) % size, 0).a;
  return mix(mix(t00, t10, w.x), mix(t01, t11, w.x), w.y);
}

