/* G-buffer pass, fragment stage.
 *
 * Writes what every later pass reads, per pixel:
 *   out_albedo   rgb albedo (checker or plain colour), a = 1 where a surface was hit
 *   out_position xyz world position,                  w = 1 where a surface was hit
 *   out_normal   xyz world shading normal, unit and turned towards the camera
 *                (open meshes show their back faces; lighting them from behind would be wrong)
 * Cleared pixels stay (0, 0, 0, 0): w = 0 means "nothing here".
 */
void main()
{
  vec3 n = normalize(world_nor);
  if (!gl_FrontFacing) {
    n = -n;
  }
  vec3 albedo = color.rgb;
  if (color.a > 0.0) {
    /* checker: color.a is the square size in local units; alternate by integer cell parity */
    ivec2 cell = ivec2(floor(local_pos.xy / color.a));
    bool odd = ((cell.x + cell.y) & 1) != 0;
    albedo = odd ? checker_dark.rgb : color.rgb;
  }
  out_albedo = vec4(albedo, 1.0);
  out_position = vec4(world_pos, 1.0);
  out_normal = vec4(n, 1.0);
}
