//! Builds an `.fmu` archive with the `zip` crate: deflate, no ZIP64, forward slashes, entries in
//! sorted order and a fixed 1980-01-01 timestamp, so the same inputs give byte-identical files.

use crate::model_description::ModelDescription;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The BSD-2-Clause notice of the FMI 2.0.5 headers and schemas the ABI was written from.
pub const FMI_LICENSE_NOTICE: &str = include_str!("../licenses/fmi2-headers-BSD-2-Clause.txt");

/// What goes into an FMU.
#[derive(Debug, Clone)]
pub struct PackageSpec {
    pub model_description: PathBuf,
    /// The cdylib (e.g. `target/release/libfmu_plant.so`); stored as
    /// `binaries/linux64/<modelIdentifier>.so`.
    pub binary: PathBuf,
    /// Copied recursively to `resources/`.
    pub resources: Option<PathBuf>,
    /// Extra `(file name, text)` notices for `documentation/licenses/`; the FMI notice is always
    /// included.
    pub licenses: Vec<(String, String)>,
    /// Hand-written pages copied recursively to `documentation/`; its top-level `.html` files
    /// are linked from the generated `documentation/index.html`.
    pub documentation: Option<PathBuf>,
}

fn collect_dir(
    dir: &Path,
    prefix: &str,
    out: &mut BTreeMap<String, PathBuf>,
) -> Result<(), String> {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{}: {e}", dir.display()))?;
    entries.sort_by_key(|e| e.file_name());
    for e in entries {
        let path = e.path();
        let meta =
            std::fs::symlink_metadata(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        if meta.file_type().is_symlink() {
            return Err(format!(
                "{}: symbolic links are not allowed in an FMU",
                path.display()
            ));
        }
        let name = e
            .file_name()
            .into_string()
            .map_err(|n| format!("{}: file name {n:?} is not UTF-8", dir.display()))?;
        if name.contains('\\') {
            return Err(format!("{}: backslash in a file name", path.display()));
        }
        let key = format!("{prefix}{name}");
        if meta.is_dir() {
            collect_dir(&path, &format!("{key}/"), out)?;
        } else {
            out.insert(key, path);
        }
    }
    Ok(())
}

/// Writes the FMU to `out` (via a temporary file renamed into place, so a failed build never
/// leaves a corrupted archive). Returns the modelIdentifier.
pub fn build_fmu(spec: &PackageSpec, out: &Path) -> Result<String, String> {
    let xml = std::fs::read(&spec.model_description)
        .map_err(|e| format!("{}: {e}", spec.model_description.display()))?;
    let text = std::str::from_utf8(&xml)
        .map_err(|_| format!("{}: not UTF-8", spec.model_description.display()))?;
    let md = ModelDescription::parse(text)
        .map_err(|e| format!("{}: {e}", spec.model_description.display()))?;
    md.check().map_err(|p| {
        format!(
            "{}: breaks {} rule(s): {}",
            spec.model_description.display(),
            p.len(),
            p.join("; ")
        )
    })?;
    let id = md
        .model_identifier()
        .ok_or_else(|| {
            format!(
                "{}: no CoSimulation element",
                spec.model_description.display()
            )
        })?
        .to_string();
    let binary =
        std::fs::read(&spec.binary).map_err(|e| format!("{}: {e}", spec.binary.display()))?;
    if !binary.starts_with(b"\x7fELF") {
        return Err(format!(
            "{}: not an ELF shared object",
            spec.binary.display()
        ));
    }

    // Name -> contents, sorted by name.
    let mut files: BTreeMap<String, Vec<u8>> = BTreeMap::new();
    files.insert("modelDescription.xml".into(), xml);
    files.insert(format!("binaries/linux64/{id}.so"), binary);
    files.insert(
        "documentation/licenses/fmi2-headers-BSD-2-Clause.txt".into(),
        FMI_LICENSE_NOTICE.as_bytes().to_vec(),
    );
    for (name, textv) in &spec.licenses {
        if name.contains(['/', '\\']) || name.is_empty() || name == ".." {
            return Err(format!(
                "licence file name \"{name}\" must be a plain file name"
            ));
        }
        files.insert(
            format!("documentation/licenses/{name}"),
            textv.as_bytes().to_vec(),
        );
    }
    let mut pages = Vec::new();
    if let Some(doc) = &spec.documentation {
        let mut found = BTreeMap::new();
        collect_dir(doc, "documentation/", &mut found)?;
        for (k, p) in found {
            if k == "documentation/index.html" || k.starts_with("documentation/licenses/") {
                return Err(format!(
                    "{}: {k} is written by the packager; name the page otherwise",
                    p.display()
                ));
            }
            let rel = &k["documentation/".len()..];
            if !rel.contains('/') && rel.ends_with(".html") {
                pages.push(rel.to_string());
            }
            files.insert(
                k,
                std::fs::read(&p).map_err(|e| format!("{}: {e}", p.display()))?,
            );
        }
    }
    files.insert(
        "documentation/index.html".into(),
        crate::documentation::index_html(&md, &pages).into_bytes(),
    );
    if let Some(res) = &spec.resources {
        let mut found = BTreeMap::new();
        collect_dir(res, "resources/", &mut found)?;
        for (k, p) in found {
            files.insert(
                k,
                std::fs::read(&p).map_err(|e| format!("{}: {e}", p.display()))?,
            );
        }
    }

    let dir = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let tmp =
        tempfile::NamedTempFile::new_in(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    {
        let mut zip = zip::ZipWriter::new(tmp.as_file());
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .last_modified_time(zip::DateTime::default())
            .unix_permissions(0o644)
            .large_file(false);
        for (name, data) in &files {
            zip.start_file(name.as_str(), opts)
                .map_err(|e| format!("{}: {e}", out.display()))?;
            zip.write_all(data)
                .map_err(|e| format!("{}: {e}", out.display()))?;
        }
        zip.finish()
            .map_err(|e| format!("{}: {e}", out.display()))?;
    }
    // NamedTempFile is created 0600; an FMU is an ordinary readable file.
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(tmp.path(), std::fs::Permissions::from_mode(0o644))
            .map_err(|e| format!("{}: {e}", out.display()))?;
    }
    tmp.persist(out)
        .map_err(|e| format!("{}: {e}", out.display()))?;
    Ok(id)
}
