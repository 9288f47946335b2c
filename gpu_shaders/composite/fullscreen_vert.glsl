/* Full-screen triangle: clip-space positions come in directly; uv spans [0, 1] on screen. */
void main()
{
  uv = pos * 0.5 + 0.5;
  gl_Position = vec4(pos, 0.0, 1.0);
}
