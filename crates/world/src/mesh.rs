//! Triangle meshes from Wavefront OBJ files.

use std::path::{Path, PathBuf};

/// An indexed triangle mesh in local coordinates (metres, `z` up).
#[derive(Clone, Debug, PartialEq)]
pub struct TriMesh {
    pub vertices: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
}

/// A problem with an OBJ file; always names the file.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    #[error("{path}: cannot load OBJ: {source}")]
    Load {
        path: PathBuf,
        #[source]
        source: tobj::LoadError,
    },
    #[error("{path}: OBJ has no triangles")]
    Empty { path: PathBuf },
    #[error("{path}: OBJ vertex {index} is not finite (after scaling)")]
    NonFinite { path: PathBuf, index: usize },
    #[error("{path}: {what} exceeds the limit of {limit} (simplify the model)")]
    TooLarge {
        path: PathBuf,
        what: String,
        limit: String,
    },
    #[error("{path}: OBJ face refers to vertex {index}, but the model has {count} vertices")]
    BadIndex {
        path: PathBuf,
        index: u32,
        count: usize,
    },
}

impl TriMesh {
    pub fn bounding_radius(&self) -> f32 {
        self.vertices
            .iter()
            .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
            .fold(0.0, f32::max)
    }

    /// Half extents of the smallest origin-centred box containing the mesh.
    pub fn half_extent_about_origin(&self) -> glam::Vec3 {
        self.vertices.iter().fold(glam::Vec3::ZERO, |acc, v| {
            acc.max(glam::Vec3::from_array(*v).abs())
        })
    }

    /// Lowest local `z` of the mesh.
    pub fn min_z(&self) -> f32 {
        self.vertices
            .iter()
            .map(|v| v[2])
            .fold(f32::INFINITY, f32::min)
    }
}

/// Load every model of an OBJ file into one mesh, triangulated, scaled by `scale`. OBJ files are usually
/// `y` up; with `y_up` the mesh is rotated so that its `y` axis becomes our `z`.
pub fn load_obj(path: &Path, scale: f32, y_up: bool) -> Result<TriMesh, MeshError> {
    // The file's size bounds what the OBJ reader allocates.
    if let Ok(md) = std::fs::metadata(path)
        && md.len() > crate::limits::MAX_MESH_BYTES
    {
        return Err(MeshError::TooLarge {
            path: path.to_owned(),
            what: format!("the OBJ file's size, {} bytes,", md.len()),
            limit: format!("{} bytes", crate::limits::MAX_MESH_BYTES),
        });
    }
    let (models, _materials) = tobj::load_obj(path, &OPTS).map_err(|source| MeshError::Load {
        path: path.to_owned(),
        source,
    })?;
    build(models, path, scale, y_up)
}

/// Parse OBJ text held in memory (e.g. embedded in the binary); `path` names it in errors. Material
/// libraries are ignored.
pub fn parse_obj(bytes: &[u8], path: &Path, scale: f32, y_up: bool) -> Result<TriMesh, MeshError> {
    let mut reader = std::io::BufReader::new(bytes);
    let (models, _) =
        tobj::load_obj_buf(&mut reader, &OPTS, |_| Err(tobj::LoadError::OpenFileFailed)).map_err(
            |source| MeshError::Load {
                path: path.to_owned(),
                source,
            },
        )?;
    build(models, path, scale, y_up)
}

const OPTS: tobj::LoadOptions = tobj::LoadOptions {
    triangulate: true,
    single_index: true,
    ignore_points: true,
    ignore_lines: true,
};

fn build(
    models: Vec<tobj::Model>,
    path: &Path,
    scale: f32,
    y_up: bool,
) -> Result<TriMesh, MeshError> {
    let mut mesh = TriMesh {
        vertices: Vec::new(),
        triangles: Vec::new(),
    };
    for model in models {
        let m = model.mesh;
        let base = mesh.vertices.len() as u32;
        let count = m.positions.len() / 3;
        for (i, p) in m.positions.chunks_exact(3).enumerate() {
            let v = if y_up {
                [p[0] * scale, -p[2] * scale, p[1] * scale]
            } else {
                [p[0] * scale, p[1] * scale, p[2] * scale]
            };
            if !v.iter().all(|c| c.is_finite()) {
                return Err(MeshError::NonFinite {
                    path: path.to_owned(),
                    index: base as usize + i,
                });
            }
            mesh.vertices.push(v);
        }
        for t in m.indices.chunks_exact(3) {
            for &i in t {
                if i as usize >= count {
                    return Err(MeshError::BadIndex {
                        path: path.to_owned(),
                        index: i,
                        count,
                    });
                }
            }
            mesh.triangles.push([base + t[0], base + t[1], base + t[2]]);
        }
    }
    if mesh.triangles.len() > crate::limits::MAX_MESH_TRIANGLES {
        return Err(MeshError::TooLarge {
            path: path.to_owned(),
            what: format!("the OBJ's {} triangles", mesh.triangles.len()),
            limit: format!("{} triangles", crate::limits::MAX_MESH_TRIANGLES),
        });
    }
    if mesh.triangles.is_empty() {
        return Err(MeshError::Empty {
            path: path.to_owned(),
        });
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(name: &str, text: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("simrun-mesh-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn loads_a_quad_as_two_triangles() {
        let p = write(
            "quad.obj",
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n",
        );
        let m = load_obj(&p, 2.0, false).unwrap();
        assert_eq!(m.triangles.len(), 2);
        assert_eq!(m.vertices[2], [2.0, 2.0, 0.0]);
    }

    #[test]
    fn parses_from_memory_like_from_a_file() {
        let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
        let p = write("tri.obj", text);
        let a = load_obj(&p, 1.0, true).unwrap();
        let b = parse_obj(text.as_bytes(), &p, 1.0, true).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.vertices[2], [0.0, 0.0, 1.0], "y up becomes z up");
    }

    #[test]
    fn bad_index_is_an_error_naming_the_file() {
        let p = write("bad.obj", "v 0 0 0\nv 1 0 0\nf 1 2 9\n");
        let e = load_obj(&p, 1.0, false).unwrap_err().to_string();
        assert!(e.contains("bad.obj"), "{e}");
    }

    #[test]
    fn empty_and_missing_files_are_errors() {
        let p = write("empty.obj", "# nothing\n");
        assert!(load_obj(&p, 1.0, false).is_err());
        let e = load_obj(Path::new("/nonexistent/x.obj"), 1.0, false).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/x.obj"));
    }
}
