// Volumina GPU ray caster: the model of core/raycast.py on a full-screen quad.
// Index space is (x, y, z) voxel indices (texel centres at whole numbers); world is mm.
// Declarations (samplers, push constants) come from shaders/gpu_raycast.py, and so does
// classify(), generated from the transfer function (a 1D look-up or a tree).

const float MAX_OPACITY = 1.0 - 1e-4;

vec3 tex_coord(vec3 p) { return (p + 0.5) / vol_shape; }

vec4 lut_lookup(sampler2D lut, float v, vec2 domain, float row)
{
  float n = float(textureSize(lut, 0).x);
  float x = clamp((v - domain.x) / (domain.y - domain.x), 0.0, 1.0);
  return texture(lut, vec2((x * (n - 1.0) + 0.5) / n, row));
}

//@CLASSIFY@

ivec3 block_of(vec3 p)
{
  return ivec3(clamp(p, vec3(0.0), vol_shape - 1.0)) / BLOCK;
}

bool block_visible(ivec3 b)
{
  return texelFetch(blocks, b + ivec3(0, 0, block_layer), 0).r > 0.5;
}

/* Ray parameter where the ray leaves block b (voxel indices [BLOCK b, BLOCK (b + 1)) of
 * the clamped sample position). */
float block_exit(ivec3 b, vec3 o, vec3 d)
{
  vec3 lo = vec3(b * BLOCK), hi = lo + float(BLOCK);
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

vec3 light_and_outline(vec3 rgb, vec4 gk, vec3 view)
{
  float len = length(gk.xyz);
  if (len <= 1e-12) {
    return rgb;
  }
  vec3 n = gk.xyz / len;
  if (model == 3) {
    vec3 l = (use_light != 0) ? normalize(light_dir) : -view;
    vec3 h = normalize(l - view);
    float diffuse = abs(dot(n, l));
    float spec = pow(abs(dot(n, h)), shading.w);
    rgb = rgb * (shading.x + shading.y * diffuse) + shading.z * spec;
  }
  if (outline_mode != 0) {
    float tk = clamp(gk.w * outline_t, 0.0, 1.0);
    float mdot = sqrt(tk * (2.0 - tk));
    float vn = abs(dot(n, view));
    if (vn < mdot) {
      rgb = (outline_mode == 1) ? outline_color : mix(outline_color, rgb, vn / max(mdot, 1e-12));
    }
  }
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
      if (use_blocks != 0) {
        ivec3 b = block_of(p);
        if (!block_visible(b)) {
          /* Jump to the last sample still inside this block: the samples taken are the
           * same as without skipping (one block test per skipped run, not per step). */
          float t_exit = block_exit(b, o, d);
          int last = int(ceil((t_exit - t_in) / step_mm - 0.5)) - 2;
          i = max(i, min(last, n - 1));
          continue;
        }
      }
      vec4 s = classify(p);
      if (s.a <= 0.0) {
        continue;
      }
      vec3 rgb = s.rgb;
      if (model == 3 || outline_mode != 0) {
        rgb = light_and_outline(rgb, texture(grad_k, tex_coord(p)), dir);
      }
      float sigma = -log(1.0 - min(s.a, MAX_OPACITY)) * opacity_scale;
      float a = 1.0 - exp(-sigma * seg);
      if (model == 1) {            // emission only
        color += a * rgb;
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
