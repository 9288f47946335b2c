/* G-buffer pass, fragment stage.
 *
 * Writes what every later pass reads, per pixel:
 *   out_albedo   rgb albedo (checker or plain colour), a = 1 where a surface was hit
 *   out_position xyz world position,                  w = 1 where a surface was hit
 *   out_normal   xyz world shading normal, unit and turned towards the camera
 *                (open meshes show their back faces; lighting them from behind would be wrong),
 *                w = surface code: SURFACE_PLAIN, SURFACE_HOLDOUT or k >= 1, the k-th emitter
 * Cleared pixels stay (0, 0, 0, 0): w = 0 means "nothing here".
 *
 * Albedo: the material's linear colour, or its image at the corner UVs (repeating, as
 * Blender's Image Texture node does by default) or the mesh's vertex colours (image_mode 3,
 * interpolated across each triangle): image_mode 1 filters bilinearly between
 * texel centres, 2 takes the closest texel.  Filtering is done here with texelFetch so the
 * result does not depend on the texture's sampler state.
 */
void main()
{
  if (alpha_clip > 0.0 && sample_alpha(tex_uv) < alpha_clip) {
    discard; /* a cut-out (leaves, decals): nothing here */
  }
  vec3 n = normalize(world_nor);
  if (!gl_FrontFacing) {
    n = -n;
  }
  vec3 albedo = (image_mode == 3) ? vertex_color : (image_mode != 0) ? sample_image(tex_uv) : base_color;
  if (checker_size > 0.0) {
    /* checker: squares of checker_size local units; alternate by integer cell parity */
    ivec2 cell = ivec2(floor(local_pos.xy / checker_size));
    bool odd = ((cell.x + cell.y) & 1) != 0;
    albedo = odd ? checker_dark : base_color;
  }
  out_albedo = vec4(albedo, 1.0);
  out_position = vec4(world_pos, 1.0);
  out_normal = vec4(n, float(surface)); /* w: the surface code (plain, holdout, emitter k) */
}
