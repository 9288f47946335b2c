/* Overlay blit: one full-screen triangle in clip space; uv spans [0, 1] over the viewport
 * (the 3D view region the draw handler runs in, or the test's offscreen). */
void main()
{
  uv = pos * 0.5 + 0.5;
  gl_Position = vec4(pos, 0.0, 1.0);
}
