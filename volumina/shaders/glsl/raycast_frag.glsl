// Volumina GPU ray caster: the model of core/raycast.py on a full-screen quad.
// Index space is (x, y, z) voxel indices (texel centres at whole numbers); world is mm.
// Declarations (samplers, push constants) come from shaders/gpu_raycast.py, and so does
// classify(), generated from the transfer function (a 1D look-up or a tree).

const float MAX_OPACITY = 1.0 - 1e-4;

vec3 tex_coord(vec3 p) { return (p + 0.5) / vol_shape; }

/* Linear interpolation along the look-up table's row ``row`` (0..1, the image's), by hand:
 * two texel reads where the filtered 2D read takes four, and exact weights. */
vec4 lut_lookup(sampler2D lut, float v, vec2 domain, float row)
{
  ivec2 size = textureSize(lut, 0);
  float x = clamp((v - domain.x) / (domain.y - domain.x), 0.0, 1.0) * float(size.x - 1);
  int i0 = min(int(x), size.x - 2);
  int r = int(row * float(size.y));
  return mix(texelFetch(lut, ivec2(i0, r), 0), texelFetch(lut, ivec2(i0 + 1, r), 0), x - float(i0));
}

vec4 gk_sample;    // the gradient (and value) texel classify() read, where it reads it

//@CLASSIFY@

ivec3 block_of(vec3 p)
{
  return ivec3(clamp(p, vec3(0.0), vol_shape - 1.0)) / BLOCK;
}

/* 0 for a visible block, else the edge in blocks of the cube of empty blocks that has b at
 * a corner and extends from it the way the ray heads (core.raycast.empty_reach), from the
 * table for the ray's octant, which starts at layer z0. */
int block_reach(ivec3 b, int z0)
{
  return int(texelFetch(blocks, b + ivec3(0, 0, z0), 0).r);
}

/* Ray parameter where the ray leaves that cube: along an axis the ray climbs, at voxel
 * index BLOCK (b + reach); along one it descends, at BLOCK (b - reach + 1) (indices of the
 * clamped sample position). */
float block_exit(ivec3 b, int reach, vec3 o, vec3 d)
{
  vec3 lo = vec3((b - (reach - 1)) * BLOCK), hi = vec3((b + reach) * BLOCK);
  vec3 t = vec3(1e30);
  for (int a = 0; a < 3; a++) {
    if (d[a] > 0.0) {
      t[a] = (hi[a] - o[a]) / d[a];
    }
    else if (d[a] < 0.0) {
      t[a] = (lo[a] - o[a]) / d[a];
    }
  }
  return min(min(t.x, t.y), t.z);
}

/* x^SHININESS by squaring when the exponent is a whole number (compiled in: the loop
 * unrolls), else pow(): two transcendentals per lit sample are most of the lighting. */
float specular_power(float x)
{
#if SHININESS_INT >= 0
  float result = 1.0, base = x;
  for (int e = SHININESS_INT; e > 0; e >>= 1) {
    if ((e & 1) != 0) {
      result *= base;
    }
    base *= base;
  }
  return result;
#else
  return pow(x, shading.w);
#endif
}

vec3 light_and_outline(vec3 rgb, vec4 gk, vec3 view)
{
  float len2 = dot(gk.xyz, gk.xyz);
  if (len2 <= 1e-24) {
    return rgb;
  }
  vec3 n = gk.xyz * inversesqrt(len2);
#if MODEL_ID == 3
#if HEADLIGHT
  float diffuse = abs(dot(n, view));      // light from the eye: the half vector is -view too
  float spec = specular_power(diffuse);
#else
  vec3 l = normalize(light_dir);
  vec3 h = normalize(l - view);
  float diffuse = abs(dot(n, l));
  float spec = specular_power(abs(dot(n, h)));
#endif
  rgb = rgb * (shading.x + shading.y * diffuse) + shading.z * spec;
#endif
#if OUTLINE_ID != 0
  float tk = clamp(gk.w * outline_t, 0.0, 1.0);
  float mdot = sqrt(tk * (2.0 - tk));
  float vn = abs(dot(n, view));
  if (vn < mdot) {
    rgb = (outline_mode == 1) ? outline_color : mix(outline_color, rgb, vn / max(mdot, 1e-12));
  }
#endif
  return rgb;
}

void main()
{
  vec3 origin, dir;
  camera_ray(origin, dir);
  vec3 o = (world_to_index * vec4(origin, 1.0)).xyz;
  vec3 d = mat3(world_to_index) * dir;
  vec3 t0 = (vec3(-0.5) - o) / d;
  vec3 t1 = (vol_shape - 0.5 - o) / d;
  vec3 tmin = min(t0, t1), tmax = max(t0, t1);
  for (int a = 0; a < 3; a++) {   // rays parallel to a face: inside the slab or not at all
    if (d[a] == 0.0) {
      bool inside = o[a] >= -0.5 && o[a] <= vol_shape[a] - 0.5;
      tmin[a] = inside ? -1e30 : 1e30;
      tmax[a] = inside ? 1e30 : -1e30;
    }
  }
  float t_in = max(max(tmin.x, tmin.y), tmin.z);
  float t_out = min(min(tmax.x, tmax.y), tmax.z);
  vec3 color = vec3(0.0);
  float trans = 1.0;
  /* The ray's empty-reach table: its octant numbered as gpu_raycast._octants does (a zero
   * component counts as climbing); -1 when the image has none for it: march every step. */
  int z0 = reach_z0(int(d.x < 0.0) + 2 * int(d.y < 0.0) + 4 * int(d.z < 0.0));
  if (t_out > max(t_in, 0.0)) {
    int n = max(int(ceil((t_out - t_in) / step_mm - 1e-6)), 1);
    for (int i = 0; i < n; i++) {
      if (model != 1 && trans < ert) {
        break;
      }
      float start = t_in + float(i) * step_mm;
      float seg = clamp(t_out - start, 0.0, step_mm);
      if (seg <= 0.0) {
        break;
      }
      vec3 p = o + (start + 0.5 * seg) * d;
      if (use_blocks != 0 && z0 >= 0) {
        ivec3 b = block_of(p);
        int reach = block_reach(b, z0);
        if (reach > 0) {
          /* Jump to the last sample still inside the empty cube ahead of this block: the
           * samples taken are the same as without skipping (one test per jump, and where
           * nothing visible lies ahead a jump crosses many blocks). */
          float t_exit = block_exit(b, reach, o, d);
          int last = int(ceil((t_exit - t_in) / step_mm - 0.5)) - 2;
          i = max(i, min(last, n - 1));
          continue;
        }
      }
      vec4 s = classify(p);
#if LOG_LUT
      if (s.a >= 0.0) {            // the table holds log2(1 - opacity): 0 is transparent
        continue;
      }
#else
      if (s.a <= 0.0) {
        continue;
      }
#endif
      vec3 rgb = s.rgb;
#if VALUE_IN_GRADIENT
      rgb = light_and_outline(rgb, gk_sample, dir);
#elif MODEL_ID == 3 || OUTLINE_ID != 0
      rgb = light_and_outline(rgb, texture(grad_k, tex_coord(p)), dir);
#endif
#if LOG_LUT
      float tau = -0.69314718 * s.a * opacity_scale * seg;       // sigma ds; s.a = log2(1 - opacity)
#else
      float tau = -log(1.0 - min(s.a, MAX_OPACITY)) * opacity_scale * seg;
#endif
      float a = 1.0 - exp(-tau);
      if (model == 1) {            // emission only: Eq. 2.13 without absorption, exact at any step
        color += tau * rgb;
      }
      else {
        if (model != 0) {          // not absorption only
          color += trans * a * rgb;
        }
        trans *= 1.0 - a;
      }
    }
  }
  vec3 rgb_out = (model == 0) ? trans * background : color + ((model == 1) ? background : trans * background);
  frag_color = vec4(rgb_out, (model == 1) ? 0.0 : 1.0 - trans);
}
