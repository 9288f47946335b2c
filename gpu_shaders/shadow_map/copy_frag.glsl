/* One visibility image into a layer of the visibility array (the one-pass visibility draw
 * writes its second to eighth lights into images of their own: Blender attaches a texture to
 * one colour slot of a framebuffer only, so one draw cannot write several layers of one array). */
void main()
{
  out_vis = texelFetch(source, ivec2(gl_FragCoord.xy), 0).r;
}
