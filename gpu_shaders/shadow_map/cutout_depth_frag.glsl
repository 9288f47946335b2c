/* Shadow-map depth pass of a cut-out caster, fragment stage: depth_frag.glsl's linear depth, and no
 * depth where the material's opacity (its alpha image at the UVs, alpha_lib.glsl) is below
 * alpha_clip, so the shadow has the surface's holes (leaf-shaped shadows).  alpha_clip 0 draws the
 * triangles as they are (the opaque materials of a cut-out object).
 */
void main()
{
  if (alpha_clip > 0.0 && sample_alpha(tex_uv) < alpha_clip) {
    discard;
  }
  gl_FragDepth = clamp((lin_depth - depth_near) * depth_inv_range, 0.0, 1.0);
  out_unused = vec4(1.0);
}
