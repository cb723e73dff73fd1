// Object-order volume rendering (thesis 2.4.1, Fig. 2.7-2.8): one textured proxy slice per
// draw, composited back to front by the blend stage (premultiplied "over"). Each fragment
// meets its slice plane where the pixel's ray crosses it: the same sample a textured
// polygon cut from the volume's box would show. Planes are axis-aligned (perpendicular to
// the array axis most facing the viewer) or view-aligned (perpendicular to the view).

const float MAX_OPACITY = 1.0 - 1e-4;

vec4 lut_lookup(float v)
{
  float n = float(textureSize(lut0, 0).x);
  float x = clamp((v - domain.x) / (domain.y - domain.x), 0.0, 1.0);
  return texture(lut0, vec2((x * (n - 1.0) + 0.5) / n, 0.5));
}

void main()
{
  vec3 origin, dir;
  camera_ray(origin, dir);
  float facing = dot(plane.xyz, dir);
  if (abs(facing) < 1e-8) {
    discard;
  }
  float t = (plane.w - dot(plane.xyz, origin)) / facing;
  vec3 p = (world_to_index * vec4(origin + t * dir, 1.0)).xyz;
  if (t <= 0.0 || any(lessThan(p, vec3(-0.5))) || any(greaterThan(p, vol_shape - 0.5))) {
    discard;
  }
  vec4 s = lut_lookup(texture(f_scalar, (p + 0.5) / vol_shape).r);
  float seg = spacing_mm / abs(facing);          // path length between neighbouring planes
  float sigma = -log(1.0 - min(s.a, MAX_OPACITY)) * opacity_scale;
  float a = 1.0 - exp(-sigma * seg);
  frag_color = vec4(s.rgb * a, a);
}
