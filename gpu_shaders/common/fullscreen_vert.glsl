/* Full-screen triangle, the vertex stage of every full-screen pass (see
 * gpu_util.fullscreen_shader): clip-space positions come in directly; uv spans [0, 1] over
 * the viewport (a render target, or the 3D view region the overlay blits into). */
void main()
{
  uv = pos * 0.5 + 0.5;
  gl_Position = vec4(pos, 0.0, 1.0);
}
