#ifndef sable_mesh_finite_volume_geometry_h
#define sable_mesh_finite_volume_geometry_h

#include <deal.II/base/index_set.h>
#include <deal.II/base/point.h>
#include <deal.II/base/tensor.h>
#include <deal.II/dofs/dof_handler.h>
#include <deal.II/lac/trilinos_sparse_matrix.h>
#include <deal.II/lac/trilinos_sparsity_pattern.h>

#include <sable/mesh/geometry.h>

#include <vector>

namespace Sable
{
  /**
   * The cell and face data of the cell-wise (DG0) discretisation on the
   * current mesh, for the locally owned cells and one layer of ghosts.
   *
   * Every interface between two cells appears once, with its cells in a
   * canonical order (a before b by CellId) and its geometry taken from the
   * finer side, so that every rank computes bit-identical face quantities and
   * the fluxes are exactly antisymmetric. On a hanging face each fine subface
   * is an interface of its own.
   */
  template <int dim>
  class FiniteVolumeGeometry
  {
  public:
    /** One cell. */
    struct Cell
    {
      typename dealii::DoFHandler<dim>::active_cell_iterator iterator;
      dealii::types::global_dof_index                        dof;
      bool                                                   owned;
      /**
       * The entry of an owned cell in the local storage of a vector on
       * owned_dofs (vector.begin()[position]); -1 for a ghost. Loops over
       * every cell read vectors through it instead of a global-index lookup
       * per entry.
       */
      int                position;
      dealii::Point<dim> centroid;
      double             volume;
      double             h;
    };

    /** An interface between cells a and b (local indices). */
    struct InteriorFace
    {
      unsigned int a, b;
      /** Unit normal from a to b. */
      dealii::Tensor<1, dim> normal;
      /** Unit vector from the centroid of a to that of b. */
      dealii::Tensor<1, dim> direction;
      double                 area;
      /** Distance between the centroids. */
      double distance;
      /**
       * The face's axis in cell a and in cell b: its face number there
       * over two (children keep their parent's axes, so a field per axis
       * survives refinement).
       */
      unsigned char axis_a, axis_b;
    };

    /** A boundary face of an owned cell. */
    struct BoundaryFace
    {
      unsigned int a;
      /** The face's number in cell a. */
      unsigned int               face_no;
      dealii::types::boundary_id id;
      BoundaryKind               kind;
      /** Outward unit normal. */
      dealii::Tensor<1, dim> normal;
      /** Unit vector from the centroid of a to the face centre. */
      dealii::Tensor<1, dim> direction;
      dealii::Point<dim>     center;
      double                 area;
      /** Distance from the centroid to the face centre. */
      double distance;
    };

    /**
     * The sparsity of a cell-to-cell operator on this mesh: the diagonal and
     * one coupling per interior face (also across hanging faces).
     */
    void
    make_sparsity(dealii::TrilinosWrappers::SparsityPattern &sparsity) const;

    /**
     * Where a face-by-face assembly into a matrix of make_sparsity()'s
     * pattern writes: for each interior face its entries (a, b) and (b, a)
     * (null where the row is not owned), for each cell its diagonal (null
     * for a ghost). Writing through them costs no map lookup or row search
     * per entry, as an add by global indices does (a cost that grows with
     * the mesh); they stay valid until the matrix is reinitialised.
     */
    struct MatrixEntries
    {
      std::vector<double *> ab, ba, diagonal;

      /**
       * Add the coupling -T of interior face @p i to its entries (a, b) and
       * (b, a), where they are owned: T (e_a - e_b)(e_a - e_b)^T without
       * its diagonal part, which the caller sums per cell.
       */
      void
      couple(const unsigned int i, const double T) const
      {
        if (ab[i])
          *ab[i] -= T;
        if (ba[i])
          *ba[i] -= T;
      }
    };

    /** The entries of @p matrix (of make_sparsity()'s pattern). */
    MatrixEntries
    locate_entries(dealii::TrilinosWrappers::SparseMatrix &matrix) const;

    /**
     * The part of the centroid distance of face @p f on the side of cell
     * @p side (f.a or f.b), split in proportion to the cells' sizes.
     */
    double
    distance_on_side(const InteriorFace &f, const unsigned int side) const
    {
      const double ha = cells[f.a].h, hb = cells[f.b].h;
      return f.distance * (side == f.a ? ha : hb) / (ha + hb);
    }

    /**
     * The face neighbours of local cell @p c (owned: all of them), sorted,
     * each once, with the vector from c's centroid to theirs (from the
     * faces, so that it is right across a periodic boundary too).
     */
    std::vector<std::pair<unsigned int, dealii::Tensor<1, dim>>>
    neighbours(const unsigned int c) const;

    /** Rebuild everything for the current mesh of @p dof_handler. */
    void
    reinit(const dealii::DoFHandler<dim> &dof_handler,
           const BoundaryConditions<dim> &boundary_conditions);

    /**
     * What a face loop that only moves values between a face's two cells
     * reads of it: its cells and its area, as in interior_faces. These are
     * 16 bytes of a face's full record (64 in 2D, 80 in 3D); at a million
     * cells such loops are bound by the bytes they read.
     */
    struct FaceLink
    {
      unsigned int a, b;
      double       area;
    };

    std::vector<Cell> cells;
    /**
     * The cells' volumes, sizes h and ownership, as in cells, in arrays of
     * their own: a cell loop that reads nothing else of a cell then streams
     * 17 bytes per cell instead of its record (72 bytes in 2D, 80 in 3D).
     */
    std::vector<double> cell_volume, cell_h;
    /** (See cell_volume.) */
    std::vector<char>         cell_owned;
    std::vector<InteriorFace> interior_faces;
    /** interior_faces[i]'s cells and area, for the loops that need no more. */
    std::vector<FaceLink>     face_links;
    std::vector<BoundaryFace> boundary_faces;

    /** For every cell, the interior faces it touches (CSR over cells). */
    std::vector<unsigned int> cell_face_start, cell_faces;
    /** For every owned cell, its boundary faces (CSR over cells). */
    std::vector<unsigned int> cell_bface_start, cell_bfaces;

    /** Local index of an active cell, by active_cell_index (or -1). */
    std::vector<int> local_index;

    dealii::IndexSet owned_dofs, relevant_dofs;

    /** The communicator of the mesh. */
    MPI_Comm communicator = MPI_COMM_WORLD;

    /** Smallest h over the owned cells of all ranks. */
    double min_h = 0;
  };
} // namespace Sable

#endif
