/* Shadow-map depth pass of a cut-out caster (leaves, decals, an alpha-checker), vertex stage: the
 * depth pass's vertex stage (depth_vert.glsl) plus the UVs its fragment stage reads the opacity at.
 */
void main()
{
  lin_depth = dot(axis.xyz, pos) + axis.w;
  tex_uv = uv;
  gl_Position = mvp * vec4(pos, 1.0);
}
