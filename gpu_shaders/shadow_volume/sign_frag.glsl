/* Shadow volumes, face-sign pass, fragment stage: store the face's sign. */
void main()
{
  out_sign = vec4(face_s, 0.0, 0.0, 1.0);
}
