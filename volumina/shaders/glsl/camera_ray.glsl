// The pixel's ray in world mm from the camera parameters (cam_to_world, tile, half_extent,
// projection): shared by the ray caster and the slice stacks, and the same rays as
// core/camera.py's Camera.rays.
void camera_ray(out vec3 origin, out vec3 dir)
{
  vec2 ndc = (gl_FragCoord.xy - tile.xy) / tile.zw * 2.0 - 1.0;
  if (projection == 0) {
    origin = (cam_to_world * vec4(ndc * half_extent, 0.0, 1.0)).xyz;
    dir = normalize(-cam_to_world[2].xyz);
  }
  else {
    origin = cam_to_world[3].xyz;
    dir = normalize(mat3(cam_to_world) * vec3(ndc * half_extent, -1.0));
  }
}
