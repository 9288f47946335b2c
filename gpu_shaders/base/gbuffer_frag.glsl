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

void main()
{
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
